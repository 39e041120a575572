/* d(x, goal) and its gradient for a frozen ResMLP field, one point at a time
   (field/fused_inference.py folds the weights and explains the expression).

   Row-major float64 arrays: x [n][dim], goal [dim], first [dim][2w], bias [2w],
   hidden [L][w][w] (out x in), hidden_t [L][w][w] (its transpose), hidden_bias [L][w],
   head [w], back [2w][dim]; out: d [n], g [n][dim]; scratch [(L + 4) * 2w].
   Every sum runs in a fixed order, one point after another, so a point's answer does not
   depend on the points beside it. Built with -ffp-contract=off (no FMA) and without -march:
   on x86-64 with GCC the function is also cloned for AVX2 and the clone is picked at load
   time, which only widens the vectors across independent outputs, so every number is the
   one the baseline build computes. With USE_MVEC (glibc's libmvec) GELU's erf and exp run
   two at a time through libmvec's SSE2 entry points (libmvec picks its code for the CPU):
   these may differ from libm's scalar ones in the last bits, as libm's may between CPUs. */
#include <math.h>
#include <stddef.h>

static const double INV_SQRT2 = 0.70710678118654752440;
static const double INV_SQRT_2PI = 0.39894228040143267794;

#if defined(USE_MVEC)
#include <emmintrin.h>
__m128d _ZGVbN2v_erf(__m128d); /* glibc's libmvec, SSE2 ABI: two lanes at a time */
__m128d _ZGVbN2v_exp(__m128d);
#endif
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define CLONED __attribute__((target_clones("avx2", "default")))
#else
#define CLONED
#endif

/* h (+)= GELU(a), slope = GELU'(a) (exact, erf) */
static inline void gelu(const double *a, int m, double *h, double *slope, int add) {
  int j = 0;
#if defined(USE_MVEC)
  const __m128d half = _mm_set1_pd(0.5), one = _mm_set1_pd(1.0), mhalf = _mm_set1_pd(-0.5);
  const __m128d s2 = _mm_set1_pd(INV_SQRT2), s2pi = _mm_set1_pd(INV_SQRT_2PI);
  for (; j + 2 <= m; j += 2) { /* the scalar loop's operations, in its order */
    const __m128d x = _mm_loadu_pd(a + j);
    const __m128d cdf = _mm_mul_pd(half, _mm_add_pd(one, _ZGVbN2v_erf(_mm_mul_pd(x, s2))));
    const __m128d pdf = _ZGVbN2v_exp(_mm_mul_pd(_mm_mul_pd(mhalf, x), x));
    const __m128d hv = _mm_mul_pd(x, cdf);
    _mm_storeu_pd(h + j, add ? _mm_add_pd(_mm_loadu_pd(h + j), hv) : hv);
    _mm_storeu_pd(slope + j, _mm_add_pd(cdf, _mm_mul_pd(_mm_mul_pd(x, s2pi), pdf)));
  }
#endif
  for (; j < m; ++j) {
    const double cdf = 0.5 * (1.0 + erf(a[j] * INV_SQRT2));
    h[j] = (add ? h[j] : 0.0) + a[j] * cdf;
    slope[j] = cdf + a[j] * INV_SQRT_2PI * exp(-0.5 * a[j] * a[j]);
  }
}

CLONED
void fused_distance_and_gradient(
    int n, int dim, int layers, int w, const double *x, const double *goal,
    const double *first, const double *bias, const double *hidden, const double *hidden_t,
    const double *hidden_bias, const double *head, double head_bias, const double *back,
    double *d, double *g, double *scratch) {
  const int m = 2 * w; /* the two symmetric rows f([x^, y^]) and f([y^, x^]) side by side */
  double *h = scratch, *z = h + m, *e = z + m, *slopes = e + m;
  for (int i = 0; i < n; ++i) {
    const double *xi = x + (size_t)i * dim;
    for (int j = 0; j < m; ++j) z[j] = bias[j];
    for (int c = 0; c < dim; ++c)
      for (int j = 0; j < m; ++j) z[j] += xi[c] * first[(size_t)c * m + j];
    gelu(z, m, h, slopes, 0);
    for (int k = 0; k < layers; ++k) { /* h += GELU(W h + b), as axpys over W's rows */
      const double *wt = hidden_t + (size_t)k * w * w, *b = hidden_bias + (size_t)k * w;
      double *z0 = z, *z1 = z + w; /* both rows in one sweep over the weights */
      for (int o = 0; o < w; ++o) z0[o] = z1[o] = b[o];
      for (int j = 0; j < w; ++j) {
        const double t0 = h[j], t1 = h[w + j], *row = wt + (size_t)j * w;
        for (int o = 0; o < w; ++o) {
          z0[o] += t0 * row[o];
          z1[o] += t1 * row[o];
        }
      }
      gelu(z, m, h, slopes + (size_t)(k + 1) * m, 1);
    }
    double value[2];
    for (int r = 0; r < 2; ++r) { /* SoftPlus head; e = its input VJP */
      double o = head_bias;
      for (int j = 0; j < w; ++j) o += h[r * w + j] * head[j];
      value[r] = (o > 0.0 ? o : 0.0) + log1p(exp(-fabs(o)));
      const double sig = 1.0 / (1.0 + exp(-o));
      for (int j = 0; j < w; ++j) e[r * w + j] = sig * head[j];
    }
    for (int k = layers; k >= 1; --k) { /* e += W^T (slope * e), block by block back */
      const double *wk = hidden + (size_t)(k - 1) * w * w, *s = slopes + (size_t)k * m;
      for (int j = 0; j < m; ++j) z[j] = e[j] * s[j];
      double *e0 = e, *e1 = e + w;
      for (int o = 0; o < w; ++o) {
        const double t0 = z[o], t1 = z[w + o], *row = wk + (size_t)o * w;
        for (int j = 0; j < w; ++j) {
          e0[j] += t0 * row[j];
          e1[j] += t1 * row[j];
        }
      }
    }
    const double tau = 0.5 * (value[0] + value[1]);
    double r2 = 0.0;
    for (int c = 0; c < dim; ++c) r2 += (xi[c] - goal[c]) * (xi[c] - goal[c]);
    const double r = sqrt(r2);
    d[i] = r * (1.0 + tau);
    for (int j = 0; j < m; ++j) z[j] = e[j] * slopes[j]; /* df/d(first pre-activations) */
    for (int c = 0; c < dim; ++c) {
      double grad_tau = 0.0;
      for (int j = 0; j < m; ++j) grad_tau += z[j] * back[(size_t)j * dim + c];
      const double unit = r > 0.0 ? (xi[c] - goal[c]) / r : 0.0;
      g[(size_t)i * dim + c] = unit * (1.0 + tau) + r * grad_tau;
    }
  }
}
