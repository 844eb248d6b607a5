//! Which form of the pair loop runs: one pair at a time (`scalar`), or several at a time with
//! the processor's vector unit — eight with AVX-512F (`avx512`), four with AVX2 (`avx2`), two with
//! aarch64's NEON (`neon`). Every form gives the scalar loop's bits (each lane does the same IEEE
//! operations in the same order), so the choice changes the speed only.
//!
//! By default (`auto`) the widest form this processor runs. The environment variable
//! `CRUSHDEM_SIMD` = `scalar` | `avx2` | `avx512` | `neon` | `auto`, read once per process, picks
//! one instead (to measure or test a form); a form the processor does not run, or a value that is
//! none of these, gives the scalar loop and a note (`Selection::note`). The loop runs several
//! pairs at a time only where one law with constant dashpots covers every pair
//! (`LawTable::uniform`); elsewhere the scalar loop runs whatever is selected. The kick (explicit
//! and semi-implicit) follows the same choice: four particles at a time with AVX2 (on AVX-512
//! processors too), two with NEON, one otherwise.
//!
//! The vector operations themselves (`Wide`, and its AVX2 and NEON forms) are here, shared by
//! the pair loop's lanes and the kick.

mod wide;
pub(crate) use wide::Wide;
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2;
#[cfg(target_arch = "aarch64")]
pub(crate) mod neon;

use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::OnceLock;

/// The environment variable that picks the pair loop's form.
pub const ENV: &str = "CRUSHDEM_SIMD";

/// A form of the pair loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Path {
    Scalar,
    /// Four pairs at a time (x86-64 with AVX2).
    Avx2,
    /// Eight pairs at a time (x86-64 with AVX-512F).
    Avx512,
    /// Two pairs at a time (aarch64, whose NEON every such processor has).
    Neon,
}

impl Path {
    pub const ALL: [Path; 4] = [Path::Scalar, Path::Avx2, Path::Avx512, Path::Neon];

    pub fn name(self) -> &'static str {
        match self {
            Path::Scalar => "scalar",
            Path::Avx2 => "avx2",
            Path::Avx512 => "avx512",
            Path::Neon => "neon",
        }
    }

    /// Pairs per block.
    pub fn lanes(self) -> usize {
        match self {
            Path::Scalar => 1,
            Path::Avx2 => 4,
            Path::Avx512 => 8,
            Path::Neon => 2,
        }
    }

    /// Whether this processor runs this form (detected at run time; a cached load).
    pub fn runs_here(self) -> bool {
        match self {
            Path::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Path::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(target_arch = "aarch64")]
            Path::Neon => std::arch::is_aarch64_feature_detected!("neon"),
            #[allow(unreachable_patterns)] // every form is matched above on some target
            _ => false,
        }
    }

    /// The widest form this processor runs.
    pub fn best() -> Path {
        [Path::Avx512, Path::Avx2, Path::Neon].into_iter().find(|p| p.runs_here()).unwrap_or(Path::Scalar)
    }
}

impl std::fmt::Display for Path {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The form this process runs, and how it was chosen.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Selection {
    pub path: Path,
    /// `CRUSHDEM_SIMD` as set (None: unset).
    pub requested: Option<String>,
    /// Why the request was not followed, if it was not.
    pub note: Option<String>,
}

impl Selection {
    /// The form for a request (`CRUSHDEM_SIMD`'s value; None or `auto`: the widest).
    pub fn for_request(requested: Option<&str>) -> Selection {
        let (path, note) = match requested.map(str::trim) {
            None | Some("") | Some("auto") => (Path::best(), None),
            Some(name) => match Path::ALL.into_iter().find(|p| p.name() == name) {
                Some(p) if p.runs_here() => (p, None),
                Some(p) => {
                    (Path::Scalar, Some(format!("{ENV}={name}: this processor does not run {p}; the scalar loop runs")))
                }
                None => (
                    Path::Scalar,
                    Some(format!("{ENV}={name}: not one of scalar, avx2, avx512, neon, auto; the scalar loop runs")),
                ),
            },
        };
        Selection { path, requested: requested.map(String::from), note }
    }
}

/// The selection of this process (`CRUSHDEM_SIMD`, read at the first call).
pub fn selection() -> &'static Selection {
    static S: OnceLock<Selection> = OnceLock::new();
    S.get_or_init(|| Selection::for_request(std::env::var(ENV).ok().as_deref()))
}

/// `set_path`'s choice (index into `Path::ALL`, plus one), or 0: the selection's.
static SET: AtomicU8 = AtomicU8::new(0);

/// The form of the pair loop this process runs where the law allows several pairs at a time:
/// `set_path`'s if it was called, else the selection's (a load per force evaluation).
#[inline]
pub fn path() -> Path {
    match SET.load(Ordering::Relaxed) {
        0 => selection().path,
        k => Path::ALL[k as usize - 1],
    }
}

/// Runs form `p` from now on, in the whole process (for a bench that times each form in one
/// run; the results do not change); an error if this processor does not run it.
pub fn set_path(p: Path) -> Result<(), String> {
    if !p.runs_here() {
        return Err(format!("this processor does not run the {p} form of the pair loop"));
    }
    let k = Path::ALL.iter().position(|&q| q == p).expect("every form is in ALL");
    SET.store(k as u8 + 1, Ordering::Relaxed);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_pick_a_form_the_processor_runs() {
        assert_eq!(Selection::for_request(None).path, Path::best());
        assert_eq!(Selection::for_request(Some("auto")).path, Path::best());
        let scalar = Selection::for_request(Some("scalar"));
        assert_eq!((scalar.path, scalar.note), (Path::Scalar, None));
        for p in Path::ALL {
            let s = Selection::for_request(Some(p.name()));
            assert!(s.path.runs_here());
            assert_eq!(s.path == p, p.runs_here(), "{p}: {s:?}");
            assert_eq!(s.note.is_some(), !p.runs_here(), "{p}: {s:?}");
        }
        let bad = Selection::for_request(Some("sse9"));
        assert!(bad.path == Path::Scalar && bad.note.unwrap().contains("sse9"));
    }
}
