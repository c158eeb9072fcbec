//! The architectures declared in this process, after the catalogue's: what an [`Arch`] handle
//! past the catalogue points at.
//!
//! Rows are leaked on purpose: a process declares a handful (one per `[architecture.<id>]` it
//! reads), and `&'static` rows keep [`Arch`] a `Copy` handle whose names borrow nothing.

use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard};

use super::catalogue::DECLARED_COLORS;
use super::{Arch, ArchDef, ArchForm, CATALOGUE};

static DECLARED: RwLock<Vec<&'static ArchDef>> = RwLock::new(Vec::new());

fn read() -> RwLockReadGuard<'static, Vec<&'static ArchDef>> {
    // A panic elsewhere while holding the lock leaves the rows whole (each is one push or
    // one pointer swap), so a poisoned lock is still good to read.
    DECLARED.read().unwrap_or_else(|e| e.into_inner())
}

fn write() -> RwLockWriteGuard<'static, Vec<&'static ArchDef>> {
    DECLARED.write().unwrap_or_else(|e| e.into_inner())
}

/// A spec's `[architecture.<id>]`: an id, its form and how reports show it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ArchDecl {
    /// The id `archs` lists it by, and stores and reports name it by.
    pub id: String,
    /// The legend name (default: the id).
    pub name: Option<String>,
    /// The label of dense notes and tables (default: the id).
    pub short_name: Option<String>,
    /// Its colour in figures (default: one of tab20's light shades, picked by id).
    pub color: Option<(u8, u8, u8)>,
    /// Its layers.
    pub form: ArchForm,
}

/// A declaration that cannot be taken.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DeclareError {
    /// The id is (a name of) one of the paper's architectures.
    #[error(
        "`{0}` is one of the paper's architectures; declare yours under another id (`wsrl arch list` shows the catalogue)"
    )]
    Catalogued(String),
    /// The id was declared before with other layers.
    #[error(
        "architecture `{0}` is already declared with other layers (in another spec, or in a stored cell); give the new layers a new id"
    )]
    Conflict(String),
    /// Not a usable id.
    #[error(
        "architecture id `{0}`: use lowercase letters, digits, `-` and `_` (it names figures and files)"
    )]
    BadId(String),
    /// More declared architectures than handles can number.
    #[error("more than {} architectures declared in one process", u16::MAX)]
    TooMany,
}

/// The row of `arch`.
pub(super) fn def(arch: Arch) -> &'static ArchDef {
    let i = usize::from(arch.0);
    match i.checked_sub(CATALOGUE.len()) {
        None => &CATALOGUE[i],
        // Handles past the catalogue are only made below, for rows that are never removed.
        Some(j) => read()[j],
    }
}

/// The declared architectures, in declaration order.
pub(super) fn declared() -> Vec<Arch> {
    read().iter().map(|d| d.arch).collect()
}

/// The declared architecture with this id (case-insensitive).
pub(super) fn find(id: &str) -> Option<Arch> {
    read()
        .iter()
        .find(|d| d.id.eq_ignore_ascii_case(id))
        .map(|d| d.arch)
}

fn check_id(id: &str) -> Result<(), DeclareError> {
    let catalogued = CATALOGUE.iter().any(|d| {
        [d.id, d.fork_name, d.paper_name]
            .iter()
            .any(|n| n.eq_ignore_ascii_case(id))
    });
    if catalogued {
        return Err(DeclareError::Catalogued(id.to_string()));
    }
    let ok = !id.is_empty()
        && id
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_');
    if !ok {
        return Err(DeclareError::BadId(id.to_string()));
    }
    Ok(())
}

fn leak(s: &str) -> &'static str {
    Box::leak(s.to_string().into_boxed_str())
}

fn default_color(id: &str) -> (u8, u8, u8) {
    let pick = usize::from(blake3::hash(id.as_bytes()).as_bytes()[0]) % DECLARED_COLORS.len();
    DECLARED_COLORS[pick]
}

fn row(arch: Arch, decl: &ArchDecl, below: Option<&ArchDef>) -> &'static ArchDef {
    let name = |given: &Option<String>, old: Option<&'static str>| match (given, old) {
        (Some(s), _) => leak(s),
        (None, Some(old)) => old,
        (None, None) => leak(&decl.id),
    };
    Box::leak(Box::new(ArchDef {
        arch,
        id: below.map_or_else(|| leak(&decl.id), |b| b.id),
        paper_name: name(&decl.name, below.map(|b| b.paper_name)),
        fork_name: "",
        short_name: name(&decl.short_name, below.map(|b| b.short_name)),
        form: Some(decl.form.clone()),
        color: decl
            .color
            .or(below.map(|b| b.color))
            .unwrap_or_else(|| default_color(&decl.id)),
    }))
}

/// Declares `decl`: a new handle, or the one its id has if the layers agree (names and colour
/// given here replace the old ones).
pub(super) fn declare(decl: ArchDecl) -> Result<Arch, DeclareError> {
    check_id(&decl.id)?;
    let mut rows = write();
    if let Some(j) = rows
        .iter()
        .position(|d| d.id.eq_ignore_ascii_case(&decl.id))
    {
        let old = rows[j];
        if old.form.as_ref().is_some_and(|f| *f != decl.form) {
            return Err(DeclareError::Conflict(decl.id));
        }
        rows[j] = row(old.arch, &decl, Some(old));
        return Ok(old.arch);
    }
    let arch = handle(rows.len())?;
    rows.push(row(arch, &decl, None));
    Ok(arch)
}

/// The architecture an id read from a file names: the catalogue's or a declared one, or a new
/// handle known by id only (its layers unknown until its declaration is read).
pub(super) fn named(id: &str) -> Result<Arch, DeclareError> {
    if let Some(a) = Arch::from_id(id) {
        return Ok(a);
    }
    check_id(id)?;
    let mut rows = write();
    // Another thread may have named it between the lookup and the lock.
    if let Some(d) = rows.iter().find(|d| d.id.eq_ignore_ascii_case(id)) {
        return Ok(d.arch);
    }
    let arch = handle(rows.len())?;
    let id = leak(id);
    rows.push(Box::leak(Box::new(ArchDef {
        arch,
        id,
        paper_name: id,
        fork_name: "",
        short_name: id,
        form: None,
        color: default_color(id),
    })));
    Ok(arch)
}

fn handle(declared_index: usize) -> Result<Arch, DeclareError> {
    u16::try_from(CATALOGUE.len() + declared_index)
        .map(Arch)
        .map_err(|_| DeclareError::TooMany)
}
