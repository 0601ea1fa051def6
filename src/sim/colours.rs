//! Colours: per-class default colours, colour words, and reading VLA-3D attribute CSVs.
