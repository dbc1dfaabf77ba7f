//! The built-in types of every role, one file per type (its spec struct and its typetag
//! registration). Adding a type is adding a file here and its `mod` line.

pub mod baseline;
pub mod learner;
pub mod measure;
pub mod measurement;
pub mod plant;
pub mod policy;
pub mod task;
