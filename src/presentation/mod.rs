//! The presentation layer: an analysed run drawn and written up. The
//! figures ([`figures`], feature `figures`), the report ([`report`]) and
//! the one call that writes what an analysis produces ([`results`]).

#[cfg(feature = "figures")]
pub mod figures;
#[cfg(feature = "figures")]
pub mod report;
pub(crate) mod results;
