#pragma once
/// CALIBENCH_CLONES before a function compiles it twice, for x86-64-v3 (AVX2, FMA, BMI2)
/// and for the baseline ISA, and picks one when the program loads (GCC's target_clones,
/// through an ifunc). Hot loops gain wide vectors, gathers and SSE4.1 rounding without the
/// build depending on the machine it runs on. Elsewhere (other compilers or architectures) it
/// is empty.
///
/// A source that uses it should be compiled with -ffp-contract=off (no FMA contraction), so
/// that both versions compute the same bits and the outputs do not depend on the machine.
///
/// CALIBENCH_AVX2_DISPATCH is 1 where hand-written AVX2 kernels are compiled (functions with
/// __attribute__((target("avx2")))); use_avx2() says whether they may run: the CPU has AVX2
/// and the environment does not set CALIBENCH_NO_AVX2 (the tests set it to compare the two
/// paths bit for bit; it does not affect the CALIBENCH_CLONES functions). use_avx512() says the
/// same of the AVX-512 kernels.
#include <cstdlib>

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#if defined(CALIBENCH_NO_TARGET_CLONES)
// ThreadSanitizer builds (CMakeLists.txt): an ifunc resolver runs while the dynamic loader
// relocates the program, before the TSan runtime is set up, and its instrumented code crashes
// there. They compile the baseline version only.
#define CALIBENCH_CLONES
#else
#define CALIBENCH_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#endif
#define CALIBENCH_AVX2_DISPATCH 1
#include <immintrin.h>
namespace calibench {
inline bool use_avx2() {
  static const bool cpu = __builtin_cpu_supports("avx2");
  return cpu && std::getenv("CALIBENCH_NO_AVX2") == nullptr;
}
/// Whether the hand-written AVX-512 kernels (__attribute__((target("avx512f,avx512bw,
/// avx512dq,avx512vl")))) may run: the CPU and the OS support AVX-512 F, BW, DQ and VL, AVX2
/// may run, and the environment does not set CALIBENCH_NO_AVX512 (which selects the AVX2
/// kernels instead, as the tests do to compare the three paths).
inline bool use_avx512() {
  static const bool cpu = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                          __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
  return cpu && use_avx2() && std::getenv("CALIBENCH_NO_AVX512") == nullptr;
}
/// use_avx512() and the CPU has AVX-512 VBMI (byte permutations): for CALIBENCH_AVX512_VBMI.
inline bool use_avx512_vbmi() {
  static const bool cpu = __builtin_cpu_supports("avx512vbmi");
  return cpu && use_avx512();
}
/// The targets of the hand-written AVX-512 kernels, which use_avx512() and use_avx512_vbmi()
/// check for.
#define CALIBENCH_AVX512 __attribute__((target("avx512f,avx512bw,avx512dq,avx512vl")))
#define CALIBENCH_AVX512_VBMI \
  __attribute__((target("avx512f,avx512bw,avx512dq,avx512vl,avx512vbmi")))
/// Around AVX-512 kernels: GCC 12's AVX-512 intrinsics start some results from
/// _mm512_undefined_*(), a deliberately uninitialised value, and warn about it where they are
/// inlined (a false positive).
#define CALIBENCH_AVX512_KERNELS_BEGIN                                                 \
  _Pragma("GCC diagnostic push") _Pragma("GCC diagnostic ignored \"-Wuninitialized\"") \
      _Pragma("GCC diagnostic ignored \"-Wmaybe-uninitialized\"")
#define CALIBENCH_AVX512_KERNELS_END _Pragma("GCC diagnostic pop")
}  // namespace calibench
#else
#define CALIBENCH_CLONES
#define CALIBENCH_AVX2_DISPATCH 0
namespace calibench {
inline bool use_avx2() {
  return false;
}
inline bool use_avx512() {
  return false;
}
inline bool use_avx512_vbmi() {
  return false;
}
}  // namespace calibench
#endif
