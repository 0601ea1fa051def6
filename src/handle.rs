//! Handles: the opaque names (`obj_7`, `psg_2`) that tools take instead of numbers, and the one
//! registry that mints and resolves them (ARCHITECTURE invariant 2).
//!
//! A handle names an object record or a passage. When fusion merges two records, the loser's handle
//! keeps resolving, to the survivor. A handle the registry never minted is *unknown*; one whose thing
//! was retired (a new question cleared it) is *stale*; text that is not of the form
//! `^(obj|psg)_[0-9]+$` is *malformed*. Each is an error the MCP layer turns into a refusal naming
//! the tool to call instead.
//!
//! ```
//! use embodied_nav_mcp::handle::{Handle, HandleKind, Registry};
//! let mut reg = Registry::default();
//! let a = reg.mint(HandleKind::Object);
//! let b = reg.mint(HandleKind::Object);
//! reg.merge(b, a).unwrap();
//! assert_eq!(reg.resolve_str("obj_2").unwrap(), a);
//! assert!(Handle::parse("obj_x").is_err());
//! ```

use std::collections::BTreeMap;
use std::fmt;

/// What a handle names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum HandleKind {
    /// An object record of the graph (`obj_N`).
    Object,
    /// A passage between two objects (`psg_N`).
    Passage,
}

impl HandleKind {
    pub fn prefix(self) -> &'static str {
        match self {
            HandleKind::Object => "obj",
            HandleKind::Passage => "psg",
        }
    }
}

/// A minted handle. Numbers start at 1 and are never reused within a registry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Handle {
    pub kind: HandleKind,
    pub number: u64,
}

impl fmt::Display for Handle {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}_{}", self.kind.prefix(), self.number)
    }
}

/// The longest handle text accepted (`obj_` + 19 digits of u64).
pub const MAX_HANDLE_LEN: usize = 23;

/// The JSON Schema pattern every handle matches.
pub const HANDLE_PATTERN: &str = "^(obj|psg)_[0-9]+$";

/// Why a handle did not resolve.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HandleError {
    #[error(
        "'{0}' is not a handle: handles look like obj_7 or psg_2 and come only from this server's results"
    )]
    Malformed(String),
    #[error("{0} was never issued by this server")]
    Unknown(String),
    #[error("{0} is stale: it belonged to an earlier question and no longer names anything")]
    Stale(String),
    #[error("{got} names a {got_kind}, but a {want_kind} is needed here")]
    WrongKind {
        got: String,
        got_kind: &'static str,
        want_kind: &'static str,
    },
}

impl HandleError {
    /// Stable refusal code for the MCP layer.
    pub fn code(&self) -> &'static str {
        match self {
            HandleError::Malformed(_) => "malformed_handle",
            HandleError::Unknown(_) => "unknown_handle",
            HandleError::Stale(_) => "stale_handle",
            HandleError::WrongKind { .. } => "wrong_handle_kind",
        }
    }
}

impl Handle {
    /// Parse handle text strictly (`^(obj|psg)_[0-9]+$`).
    pub fn parse(text: &str) -> Result<Handle, HandleError> {
        let bad = || HandleError::Malformed(text.chars().take(40).collect());
        if text.len() > MAX_HANDLE_LEN {
            return Err(bad());
        }
        let (kind, digits) = if let Some(d) = text.strip_prefix("obj_") {
            (HandleKind::Object, d)
        } else if let Some(d) = text.strip_prefix("psg_") {
            (HandleKind::Passage, d)
        } else {
            return Err(bad());
        };
        if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad());
        }
        let number = digits.parse::<u64>().map_err(|_| bad())?;
        Ok(Handle { kind, number })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Entry {
    Live,
    MergedInto(Handle),
    Retired,
}

/// The one place handles are minted and resolved.
#[derive(Debug, Clone, Default)]
pub struct Registry {
    next: BTreeMap<HandleKind, u64>,
    entries: BTreeMap<Handle, Entry>,
}

impl Registry {
    /// Mint a fresh handle of `kind`.
    pub fn mint(&mut self, kind: HandleKind) -> Handle {
        let n = self.next.entry(kind).or_insert(0);
        *n += 1;
        let h = Handle { kind, number: *n };
        self.entries.insert(h, Entry::Live);
        h
    }

    /// Record that `loser` was merged into `survivor`: `loser` resolves to `survivor` from now on.
    pub fn merge(&mut self, loser: Handle, survivor: Handle) -> Result<(), HandleError> {
        let survivor = self.resolve(survivor)?;
        self.resolve(loser)?;
        if loser != survivor {
            self.entries.insert(loser, Entry::MergedInto(survivor));
        }
        Ok(())
    }

    /// Retire a handle: later uses are stale.
    pub fn retire(&mut self, h: Handle) {
        if self.entries.contains_key(&h) {
            self.entries.insert(h, Entry::Retired);
        }
    }

    /// Retire every handle (a new question begins). Numbering continues, so old text stays stale.
    pub fn retire_all(&mut self) {
        for e in self.entries.values_mut() {
            *e = Entry::Retired;
        }
    }

    /// Follow merges to the live handle.
    pub fn resolve(&self, h: Handle) -> Result<Handle, HandleError> {
        let mut cur = h;
        // Merge chains are short; the bound guards against a cycle that `merge` never creates.
        for _ in 0..=self.entries.len() {
            match self.entries.get(&cur) {
                None => return Err(HandleError::Unknown(h.to_string())),
                Some(Entry::Live) => return Ok(cur),
                Some(Entry::Retired) => return Err(HandleError::Stale(h.to_string())),
                Some(Entry::MergedInto(next)) => cur = *next,
            }
        }
        Err(HandleError::Stale(h.to_string()))
    }

    /// Parse and resolve handle text.
    pub fn resolve_str(&self, text: &str) -> Result<Handle, HandleError> {
        self.resolve(Handle::parse(text)?)
    }

    /// Parse and resolve handle text that must be of `kind`.
    pub fn resolve_kind(&self, text: &str, kind: HandleKind) -> Result<Handle, HandleError> {
        let h = self.resolve_str(text)?;
        if h.kind != kind {
            let name = |k: HandleKind| match k {
                HandleKind::Object => "object",
                HandleKind::Passage => "passage",
            };
            return Err(HandleError::WrongKind {
                got: text.to_string(),
                got_kind: name(h.kind),
                want_kind: name(kind),
            });
        }
        Ok(h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_is_strict() {
        assert_eq!(
            Handle::parse("obj_12"),
            Ok(Handle {
                kind: HandleKind::Object,
                number: 12
            })
        );
        assert_eq!(
            Handle::parse("psg_0").map(|h| h.kind),
            Ok(HandleKind::Passage)
        );
        for bad in [
            "",
            "obj_",
            "obj_-1",
            "obj_1.5",
            "OBJ_1",
            " obj_1",
            "obj_1 ",
            "box_3",
            "obj_99999999999999999999",
            "7",
        ] {
            assert!(
                matches!(Handle::parse(bad), Err(HandleError::Malformed(_))),
                "{bad:?}"
            );
        }
    }

    #[test]
    fn merges_resolve_to_the_survivor_and_retired_handles_are_stale() {
        let mut r = Registry::default();
        let (a, b, c) = (
            r.mint(HandleKind::Object),
            r.mint(HandleKind::Object),
            r.mint(HandleKind::Object),
        );
        assert_eq!(r.merge(b, a), Ok(()));
        assert_eq!(r.merge(a, c), Ok(()));
        assert_eq!(r.resolve(b), Ok(c));
        assert_eq!(
            r.resolve_str("obj_9").map_err(|e| e.code()),
            Err("unknown_handle")
        );
        r.retire_all();
        assert_eq!(r.resolve(c).map_err(|e| e.code()), Err("stale_handle"));
        // Numbering continues after a retirement, so old text never names a new thing.
        assert_eq!(r.mint(HandleKind::Object).number, 4);
    }

    #[test]
    fn kinds_are_checked() {
        let mut r = Registry::default();
        r.mint(HandleKind::Passage);
        assert_eq!(
            r.resolve_kind("psg_1", HandleKind::Object)
                .map_err(|e| e.code()),
            Err("wrong_handle_kind")
        );
    }
}
