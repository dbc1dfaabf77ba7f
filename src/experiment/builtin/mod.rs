//! The built-in types of every role, one file per type (its spec struct and its typetag
//! registration). Adding a type is adding a file here and its `mod` line.

mod baseline;
mod learner;
mod measure;
mod measurement;
mod plant;
mod policy;
mod task;
