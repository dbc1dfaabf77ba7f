//! Built-in `[baseline]` types, one file each; each registers itself with typetag.

pub mod matched_noise;
pub mod noise;
pub mod policy_only;
