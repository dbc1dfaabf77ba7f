//! Built-in `[task]` types, one file each; each registers itself with typetag.

mod none;
mod quadratic;
