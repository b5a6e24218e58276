//! softshear: quasi-static DEM of sheared soft frictional disks (composition crate).
pub use dem_box;
pub use dem_core;
pub use dem_relax;
pub use forcestat;
