//! Run-time dispatch to builds of a kernel for wider vector units.
//!
//! Declared first in `lib.rs` (`#[macro_use]`), so every module can use the
//! macros.

/// Defines `fn $name(args) -> ret` that calls the `#[inline(always)]`
/// kernel `$kernel(args)` through a build of it with the target features
/// `[...]` when the CPU has them all (chosen at run time), else the
/// baseline build. The kernels use no fused multiply-add, so every build
/// gives the same bits.
macro_rules! simd_dispatch {
    ([$($feat:tt),+] $(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty = $kernel:ident;) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                $(#[target_feature(enable = $feat)])+
                fn simd($($arg: $ty),*) -> $ret {
                    $kernel($($arg),*)
                }
                if $(std::arch::is_x86_feature_detected!($feat))&&+ {
                    // SAFETY: the CPU has every feature the function
                    // enables; calling a `target_feature` function is
                    // otherwise safe code.
                    #[allow(unsafe_code)]
                    return unsafe { simd($($arg),*) };
                }
            }
            $kernel($($arg),*)
        }
    };
    ([$($feat:tt),+] $(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) = $kernel:ident;) => {
        simd_dispatch! { [$($feat),+] $(#[$meta])* $vis fn $name($($arg: $ty),*) -> () = $kernel; }
    };
}

/// [`simd_dispatch`] for AVX2, which has four lanes where baseline x86-64
/// has two.
macro_rules! avx2_dispatch {
    ($($t:tt)*) => {
        simd_dispatch! { ["avx2"] $($t)* }
    };
}
