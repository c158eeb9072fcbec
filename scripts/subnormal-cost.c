// What a subnormal f32 costs each kind of AVX-512 operation on this core (FTZ/DAZ off, as
// the training runs): cycles (TSC) per 16-lane vector, best of 50 sweeps over 256 vectors.
// src/nn/subnormal.rs cites it: on the cores measured, multiply, FMA, divide and square
// root take a ~100-cycle assist on a subnormal input or result; add, subtract and the
// f32 <-> f64 conversions do not.
//
//   gcc -O2 -mavx512f -o /tmp/subnormal-cost scripts/subnormal-cost.c && /tmp/subnormal-cost
#include <immintrin.h>
#include <stdio.h>
#include <x86intrin.h>

#define N 4096
static float a[N] __attribute__((aligned(64))), b[N] __attribute__((aligned(64))),
    c[N] __attribute__((aligned(64)));
static double d[N] __attribute__((aligned(64)));

enum op { MUL, FMA, ADD, SQRT, DIV, WIDEN, NARROW };

static double sweep(enum op op) {
    double best = 1e30;
    for (int rep = 0; rep < 50; rep++) {
        unsigned long long t0 = __rdtsc();
        for (int i = 0; i < N; i += 16) {
            __m512 x = _mm512_load_ps(a + i), y = _mm512_load_ps(b + i), r = x;
            switch (op) {
            case MUL: r = _mm512_mul_ps(x, y); break;
            case FMA: r = _mm512_fmadd_ps(x, y, _mm512_set1_ps(1.0f)); break;
            case ADD: r = _mm512_add_ps(x, y); break;
            case SQRT: r = _mm512_sqrt_ps(x); break;
            case DIV: r = _mm512_div_ps(x, y); break;
            case WIDEN:
                _mm512_store_pd(d + i / 2, _mm512_cvtps_pd(_mm256_load_ps(a + i)));
                break;
            case NARROW:
                _mm256_store_ps(c + i, _mm512_cvtpd_ps(_mm512_load_pd(d + i / 2)));
                continue;
            }
            _mm512_store_ps(c + i, r);
        }
        double t = (double)(__rdtsc() - t0) / (N / 16);
        if (t < best) best = t;
    }
    return best;
}

static void fill(float x, float y, double z) {
    for (int i = 0; i < N; i++) a[i] = x, b[i] = y, d[i] = z;
}

int main(void) {
    const float sub = 1e-40f;
    struct { const char *what; enum op op; float x, y; double z; } cases[] = {
        {"mul, normal", MUL, 1e-3f, 0.5f, 0},
        {"mul, subnormal input", MUL, sub, 0.5f, 0},
        {"mul, subnormal result", MUL, 1e-20f, 1e-20f, 0},
        {"fma, subnormal input, normal result", FMA, sub, 0.5f, 0},
        {"add, subnormal input, normal result", ADD, sub, 1.0f, 0},
        {"sub, subnormal result", ADD, 3e-39f, -2.9e-39f, 0},
        {"sqrt, subnormal input", SQRT, sub, 0, 0},
        {"div, subnormal input", DIV, sub, 1e-8f, 0},
        {"f32 -> f64, subnormal input", WIDEN, sub, 0, 0},
        {"f64 -> f32, subnormal result", NARROW, 0, 0, 1e-40},
    };
    for (unsigned k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        fill(cases[k].x, cases[k].y, cases[k].z);
        printf("%-38s %6.1f cycles/vector\n", cases[k].what, sweep(cases[k].op));
    }
    return 0;
}
