/* Included first by every C kernel of toolpath: never a contraction into FMA (even with -march=native in
 * CFLAGS). The kernels must give the bits of numpy's separate products and sums (their numpy twins are the
 * fallback and the tests' reference). */
#ifndef TOOLPATH_STRICTFP_H
#define TOOLPATH_STRICTFP_H
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("fp-contract=off")
#elif defined(__clang__)
#pragma clang fp contract(off)
#endif
#endif
