//! The `export_plugin!` macro: the header and entry tables of a plugin crate.

/// Exports a plugin — one line per type, sections optional but in this order:
///
/// ```ignore
/// kle3_core::export_plugin!(
///     name = "my_plugin",
///     plants = [("type_name", "parameter description", MyPlant)],
///     measures = [("my_measure", "…", MyMeasure)],
///     policies = [("my_policy", "…", MyPolicy)],
///     tasks = [("my_task", "…", MyTask)],
///     learners = [("my_learner", "…", MyLearner)],
/// );
/// ```
///
/// Each type implements its role's trait ([`Plant`](crate::Plant), [`PluginMeasure`](crate::plugin::PluginMeasure), [`EquilibriumPolicy`](crate::EquilibriumPolicy),
/// [`TaskCost`](crate::TaskCost), [`Learner`](crate::Learner)) and [`FromParams`](crate::plugin::FromParams).
#[macro_export]
macro_rules! export_plugin {
    (name = $name:literal
     $(, plants = [$(($pn:literal, $pp:literal, $pt:ty)),* $(,)?])?
     $(, measures = [$(($mn:literal, $mp:literal, $mt:ty)),* $(,)?])?
     $(, policies = [$(($qn:literal, $qp:literal, $qt:ty)),* $(,)?])?
     $(, tasks = [$(($tn:literal, $tp:literal, $tt:ty)),* $(,)?])?
     $(, learners = [$(($ln:literal, $lp:literal, $lt:ty)),* $(,)?])?
     $(,)?) => {
        static KLE3_TASKS: &[$crate::plugin::TaskEntry] = &[$($($crate::plugin::TaskEntry {
            name: concat!($tn, "\0").as_ptr() as *const ::std::ffi::c_char,
            params: concat!($tp, "\0").as_ptr() as *const ::std::ffi::c_char,
            factory: $crate::plugin::export::factory::<$tt>,
            vtable: $crate::plugin::TaskVTable {
                running: $crate::plugin::export::task_running::<$tt>,
                running_gradient: $crate::plugin::export::task_running_gradient::<$tt>,
                terminal: $crate::plugin::export::task_terminal::<$tt>,
                terminal_gradient: $crate::plugin::export::task_terminal_gradient::<$tt>,
                free: $crate::plugin::export::free::<$tt>,
            },
        }),*)?];
        static KLE3_PLANTS: &[$crate::plugin::PlantEntry] = &[$($($crate::plugin::PlantEntry {
            name: concat!($pn, "\0").as_ptr() as *const ::std::ffi::c_char,
            params: concat!($pp, "\0").as_ptr() as *const ::std::ffi::c_char,
            factory: $crate::plugin::export::factory::<$pt>,
            vtable: $crate::plugin::PlantVTable {
                dims: $crate::plugin::export::dims::<$pt>,
                name: $crate::plugin::export::name::<$pt>,
                bounds: $crate::plugin::export::bounds::<$pt>,
                dynamics: $crate::plugin::export::dynamics::<$pt>,
                jacobians: $crate::plugin::export::jacobians::<$pt>,
                free: $crate::plugin::export::free::<$pt>,
            },
        }),*)?];
        static KLE3_MEASURES: &[$crate::plugin::MeasureEntry] = &[$($($crate::plugin::MeasureEntry {
            name: concat!($mn, "\0").as_ptr() as *const ::std::ffi::c_char,
            params: concat!($mp, "\0").as_ptr() as *const ::std::ffi::c_char,
            factory: $crate::plugin::export::factory::<$mt>,
            vtable: $crate::plugin::MeasureVTable {
                evaluate: $crate::plugin::export::evaluate::<$mt>,
                observe: $crate::plugin::export::observe::<$mt>,
                free: $crate::plugin::export::free::<$mt>,
            },
        }),*)?];
        static KLE3_POLICIES: &[$crate::plugin::PolicyEntry] = &[$($($crate::plugin::PolicyEntry {
            name: concat!($qn, "\0").as_ptr() as *const ::std::ffi::c_char,
            params: concat!($qp, "\0").as_ptr() as *const ::std::ffi::c_char,
            factory: $crate::plugin::export::factory::<$qt>,
            vtable: $crate::plugin::PolicyVTable {
                dims: $crate::plugin::export::policy_dims::<$qt>,
                control: $crate::plugin::export::policy_control::<$qt>,
                jacobian: $crate::plugin::export::policy_jacobian::<$qt>,
                has_lyapunov: $crate::plugin::export::policy_has_lyapunov::<$qt>,
                lyapunov_value: $crate::plugin::export::policy_lyapunov_value::<$qt>,
                lyapunov_gradient: $crate::plugin::export::policy_lyapunov_gradient::<$qt>,
                free: $crate::plugin::export::free::<$qt>,
            },
        }),*)?];
        static KLE3_LEARNERS: &[$crate::plugin::LearnerEntry] = &[$($($crate::plugin::LearnerEntry {
            name: concat!($ln, "\0").as_ptr() as *const ::std::ffi::c_char,
            params: concat!($lp, "\0").as_ptr() as *const ::std::ffi::c_char,
            factory: $crate::plugin::export::factory::<$lt>,
            vtable: $crate::plugin::LearnerVTable {
                dims: $crate::plugin::export::learner_dims::<$lt>,
                observe: $crate::plugin::export::learner_observe::<$lt>,
                predict: $crate::plugin::export::learner_predict::<$lt>,
                novelty_batch: $crate::plugin::export::learner_novelty_batch::<$lt>,
                stored_len: $crate::plugin::export::learner_stored_len::<$lt>,
                stored: $crate::plugin::export::learner_stored::<$lt>,
                min_stored_novelty: $crate::plugin::export::learner_min_stored_novelty::<$lt>,
                free: $crate::plugin::export::free::<$lt>,
            },
        }),*)?];
        /// The plugin header kle3 reads.
        #[no_mangle]
        pub extern "C" fn kle3_plugin_header() -> $crate::plugin::PluginHeader {
            $crate::plugin::PluginHeader {
                abi_version: $crate::plugin::ABI_VERSION,
                core_version: $crate::plugin::CORE_VERSION_C.as_ptr() as *const ::std::ffi::c_char,
                rustc_version: $crate::plugin::RUSTC_VERSION_C.as_ptr() as *const ::std::ffi::c_char,
                name: concat!($name, "\0").as_ptr() as *const ::std::ffi::c_char,
                plants: KLE3_PLANTS.as_ptr(),
                n_plants: KLE3_PLANTS.len(),
                measures: KLE3_MEASURES.as_ptr(),
                n_measures: KLE3_MEASURES.len(),
                policies: KLE3_POLICIES.as_ptr(),
                n_policies: KLE3_POLICIES.len(),
                tasks: KLE3_TASKS.as_ptr(),
                n_tasks: KLE3_TASKS.len(),
                learners: KLE3_LEARNERS.as_ptr(),
                n_learners: KLE3_LEARNERS.len(),
            }
        }
    };
}
