//! AVX2 where the CPU has it, plain x86-64 (or any other target) where it does not.
//!
//! The binary is built for the target's baseline (SSE2 on x86-64), so it runs on any CPU of
//! its architecture. The hot loops of the vision stages are compiled twice by `kernel!`:
//! once for the baseline and once with AVX2 enabled, and the AVX2 copy runs when the CPU
//! has the features it was compiled for. Both copies are the same Rust code, and Rust never
//! fuses a multiply and an add unless told to (`fma` is not enabled either), so they give
//! bit-identical results: only the width of the vectors differs.
//!
//! The choice is made once per process and cached. `BEADSCOPE_NO_AVX2=1` (any value but
//! empty or `0`) forces the portable copies, to measure them or to rule them out.

use std::sync::atomic::{AtomicU8, Ordering};

/// The environment variable that forces the portable kernels when set to anything but empty
/// or `0`.
pub const NO_AVX2_ENV: &str = "BEADSCOPE_NO_AVX2";

/// [`CHOICE`] before the first call of [`avx2_enabled`].
const UNDECIDED: u8 = 0;
const BASELINE: u8 = 1;
const AVX2: u8 = 2;

/// The cached choice: [`UNDECIDED`], [`BASELINE`] or [`AVX2`].
static CHOICE: AtomicU8 = AtomicU8::new(UNDECIDED);

/// Whether the AVX2 kernels run in this process: the CPU has their features and
/// [`NO_AVX2_ENV`] does not ask for the portable ones. Decided at the first call.
#[inline]
pub fn avx2_enabled() -> bool {
    match CHOICE.load(Ordering::Relaxed) {
        UNDECIDED => decide(),
        choice => choice == AVX2,
    }
}

/// Detects once; threads racing here all store the same answer.
#[cold]
fn decide() -> bool {
    let forced_off = std::env::var_os(NO_AVX2_ENV).is_some_and(|v| !v.is_empty() && v != "0");
    let on = cpu_has_avx2() && !forced_off;
    CHOICE.store(if on { AVX2 } else { BASELINE }, Ordering::Relaxed);
    on
}

/// Whether this CPU has every feature the AVX2 kernels are compiled for (`avx2`, `bmi1`,
/// `bmi2`, `lzcnt`: the x86-64-v3 level without `fma`, `f16c` and `movbe`, which the loops
/// do not use), whatever [`NO_AVX2_ENV`] says. Always `false` off x86-64.
pub fn cpu_has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("bmi1")
            && std::is_x86_feature_detected!("bmi2")
            && std::is_x86_feature_detected!("lzcnt")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Defines a function whose body is compiled twice, for the target's baseline and with AVX2,
/// and which runs the AVX2 copy when [`avx2_enabled`].
///
/// ```text
/// kernel! {
///     /// Doc of the function.
///     pub(crate) fn scale(data: &mut [f32], k: f32) {
///         for v in data { *v *= k; }
///     }
/// }
/// ```
/// defines `scale` (the dispatching function, with the given visibility and attributes)
/// and a private module of the same name holding the two copies, `scale::portable` and,
/// on x86-64 only, `scale::avx2` (a `#[target_feature]` function: calling it is `unsafe`
/// and sound only when [`cpu_has_avx2`]); the tests beside each kernel compare the two.
/// Closures in the body inherit the AVX2 features; functions it calls get them only when
/// inlined, so the hot loop itself belongs in the body. Arguments are plain identifiers,
/// and type parameters (`<M: Bound>`) must be inferable from the arguments.
macro_rules! kernel {
    (
        $(#[$attr:meta])*
        $vis:vis fn $name:ident $(<$($g:ident : $bound:path),+ $(,)?>)? ($($arg:ident : $ty:ty),* $(,)?)
            $(-> $ret:ty)? $body:block
    ) => {
        $(#[$attr])*
        #[inline]
        $vis fn $name $(<$($g: $bound),+>)? ($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            if $crate::base::simd::avx2_enabled() {
                // SAFETY: avx2_enabled() holds only on a CPU with every feature the AVX2 copy
                // is compiled for (cpu_has_avx2).
                return unsafe { $name::avx2($($arg),*) };
            }
            $name::portable($($arg),*)
        }

        /// The two copies of the function of the same name.
        mod $name {
            #[allow(unused_imports)]
            use super::*;

            /// Compiled for the target's baseline.
            pub(super) fn portable $(<$($g: $bound),+>)? ($($arg: $ty),*) $(-> $ret)? $body

            /// Compiled with AVX2 (no FMA: results equal [`portable`]'s bit for bit).
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,bmi1,bmi2,lzcnt")]
            pub(super) fn avx2 $(<$($g: $bound),+>)? ($($arg: $ty),*) $(-> $ret)? $body
        }
    };
}
pub(crate) use kernel;

#[cfg(test)]
mod tests {
    use super::*;

    kernel! {
        /// A loop that vectorises, for the macro's own test.
        fn scaled_sum(data: &[f32], k: f32) -> f32 {
            data.iter().fold(0.0, |acc, &v| acc + v * k)
        }
    }

    #[test]
    fn both_copies_of_a_kernel_agree_with_the_dispatched_one() {
        let data: Vec<f32> = (0..1000).map(|i| (i as f32).sqrt()).collect();
        let portable = scaled_sum::portable(&data, 0.3);
        assert_eq!(scaled_sum(&data, 0.3).to_bits(), portable.to_bits());
        #[cfg(target_arch = "x86_64")]
        if cpu_has_avx2() {
            // SAFETY: the CPU has the features the AVX2 copy is compiled for.
            assert_eq!(unsafe { scaled_sum::avx2(&data, 0.3) }.to_bits(), portable.to_bits());
        }
    }

    #[test]
    fn the_choice_is_made_once_and_agrees_with_the_cpu() {
        let first = avx2_enabled();
        assert_eq!(avx2_enabled(), first);
        assert_ne!(CHOICE.load(Ordering::Relaxed), UNDECIDED);
        // On without the CPU's features would be unsound; off with them only when forced.
        let forced_off = std::env::var_os(NO_AVX2_ENV).is_some_and(|v| !v.is_empty() && v != "0");
        assert_eq!(first, cpu_has_avx2() && !forced_off);
    }
}
