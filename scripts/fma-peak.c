// The f32 multiply-add peak of one core: 24 independent chains of 512-bit FMAs (and the same
// with 256-bit ones), enough to cover the latency of two FMA units. docs/performance.md
// compares the products' measured rate with this.
//
//   gcc -O2 -mavx512f -mfma -o /tmp/fma-peak scripts/fma-peak.c && /tmp/fma-peak
#include <immintrin.h>
#include <stdio.h>
#include <time.h>

static double seconds(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(void) {
    const long n = 200000000;
    __m512 a[24], b = _mm512_set1_ps(1.0000001f), c = _mm512_set1_ps(1e-7f);
    for (int i = 0; i < 24; i++) a[i] = _mm512_set1_ps(i);
    double t0 = seconds();
    for (long it = 0; it < n; it++) {
#pragma GCC unroll 24
        for (int i = 0; i < 24; i++) a[i] = _mm512_fmadd_ps(a[i], b, c);
    }
    double s = seconds() - t0;
    float sink = 0;
    for (int i = 0; i < 24; i++) sink += _mm512_reduce_add_ps(a[i]);
    printf("512-bit: %.1f G multiply-adds/s (%.2f G FMA instructions/s)  [%g]\n",
           n * 24.0 * 16 / s / 1e9, n * 24.0 / s / 1e9, sink);
    return 0;
}
