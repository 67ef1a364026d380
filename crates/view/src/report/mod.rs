//! `mapview report`: error against run time for every marcher setting, against
//! the exact ground truth (issue 5).

pub mod flip;
pub mod metrics;
pub mod plot;
pub mod record;
pub mod stiff;
pub mod tables;

pub use record::Record;
