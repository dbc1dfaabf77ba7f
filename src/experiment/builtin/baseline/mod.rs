//! Built-in `[baseline]` types, one file each; each registers itself with typetag.

mod matched_noise;
mod noise;
mod policy_only;
