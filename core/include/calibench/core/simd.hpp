#pragma once
/// CALIBENCH_CLONES before a function compiles it twice, for x86-64-v3 (AVX2, FMA, BMI2)
/// and for the baseline ISA, and picks one when the program loads (GCC's target_clones,
/// through an ifunc). Hot loops gain wide vectors, gathers and SSE4.1 rounding without the
/// build depending on the machine it runs on. Elsewhere (other compilers or architectures) it
/// is empty.
///
/// A source that uses it should be compiled with -ffp-contract=off (no FMA contraction), so
/// that both versions compute the same bits and the outputs do not depend on the machine.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define CALIBENCH_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define CALIBENCH_CLONES
#endif
