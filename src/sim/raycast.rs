//! Ray casting against the scene's boxes, shared by the camera and the lidar.
