#include "state_nvector.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <new>

// Every operation below repeats NVECTOR_SERIAL's arithmetic (SUNDIALS 6.4,
// src/nvector/serial/nvector_serial.c) for N = 4, case by case where the case
// changes the rounding (N_VLinearSum's a == b and a == -b). The fused
// operations reproduce the generic fallbacks in sundials_nvector.c, which is
// what the serial vector runs with its fused operations disabled (the default).

namespace ballwheel::sim::detail {

namespace {

using Data = std::array<double, kMaxStates>;

Data& d(N_Vector v) { return state_data(v); }

N_Vector_ID get_id(N_Vector /*v*/) { return SUNDIALS_NVEC_CUSTOM; }

void destroy(N_Vector v) {
  if (v == nullptr) return;
  delete static_cast<StateContent*>(v->content);
  v->content = nullptr;
  N_VFreeEmpty(v);
}

N_Vector clone_empty(N_Vector w) {
  N_Vector v = N_VNewEmpty(w->sunctx);
  if (v == nullptr) return nullptr;
  if (N_VCopyOps(w, v) != 0) {
    N_VFreeEmpty(v);
    return nullptr;
  }
  return v;
}

N_Vector clone(N_Vector w) {
  N_Vector v = clone_empty(w);
  if (v == nullptr) return nullptr;
  v->content = new (std::nothrow) StateContent{};
  if (v->content == nullptr) {
    N_VFreeEmpty(v);
    return nullptr;
  }
  return v;
}

template <std::size_t kN>
void space(N_Vector /*v*/, sunindextype* lrw, sunindextype* liw) {
  *lrw = static_cast<sunindextype>(kN);
  *liw = 1;
}

realtype* array_pointer(N_Vector v) { return d(v).data(); }
template <std::size_t kN>
sunindextype length(N_Vector /*v*/) { return static_cast<sunindextype>(kN); }

template <std::size_t kN>
void linear_sum(realtype a, N_Vector x, realtype b, N_Vector y, N_Vector z) {
  const Data& xd = d(x);
  const Data& yd = d(y);
  Data& zd = d(z);
  // The serial vector's special cases differ from a x + b y in rounding only
  // for a == b (VScaleSum) and a == -b (VScaleDiff); its other cases (a or b
  // = +-1, in place or not) give the same values as the plain formula.
  if (a == b) {
    for (std::size_t i = 0; i < kN; ++i) zd[i] = a * (xd[i] + yd[i]);
  } else if (a == -b) {
    for (std::size_t i = 0; i < kN; ++i) zd[i] = a * (xd[i] - yd[i]);
  } else {
    for (std::size_t i = 0; i < kN; ++i) zd[i] = a * xd[i] + b * yd[i];
  }
}

template <std::size_t kN>
void constant(realtype c, N_Vector z) { std::fill_n(d(z).begin(), kN, c); }

template <std::size_t kN>
void prod(N_Vector x, N_Vector y, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = d(x)[i] * d(y)[i];
}

template <std::size_t kN>
void div(N_Vector x, N_Vector y, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = d(x)[i] / d(y)[i];
}

template <std::size_t kN>
void scale(realtype c, N_Vector x, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = c * d(x)[i];
}

template <std::size_t kN>
void abs_value(N_Vector x, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = std::fabs(d(x)[i]);
}

template <std::size_t kN>
void inv(N_Vector x, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = 1.0 / d(x)[i];
}

template <std::size_t kN>
void add_const(N_Vector x, realtype b, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = d(x)[i] + b;
}

template <std::size_t kN>
realtype dot_prod(N_Vector x, N_Vector y) {
  double sum = 0.0;
  for (std::size_t i = 0; i < kN; ++i) sum += d(x)[i] * d(y)[i];
  return sum;
}

template <std::size_t kN>
realtype max_norm(N_Vector x) {
  double max = 0.0;
  for (std::size_t i = 0; i < kN; ++i) {
    if (std::fabs(d(x)[i]) > max) max = std::fabs(d(x)[i]);
  }
  return max;
}

template <std::size_t kN>
realtype wsqr_sum(N_Vector x, N_Vector w) {
  double sum = 0.0;
  for (std::size_t i = 0; i < kN; ++i) {
    const double p = d(x)[i] * d(w)[i];
    sum += p * p;
  }
  return sum;
}

template <std::size_t kN>
realtype wsqr_sum_mask(N_Vector x, N_Vector w, N_Vector id) {
  double sum = 0.0;
  for (std::size_t i = 0; i < kN; ++i) {
    if (d(id)[i] > 0.0) {
      const double p = d(x)[i] * d(w)[i];
      sum += p * p;
    }
  }
  return sum;
}

realtype rsqrt(double x) { return x <= 0.0 ? 0.0 : std::sqrt(x); }  // SUNRsqrt

template <std::size_t kN>
realtype wrms_norm(N_Vector x, N_Vector w) { return rsqrt(wsqr_sum<kN>(x, w) / static_cast<double>(kN)); }

template <std::size_t kN>
realtype wrms_norm_mask(N_Vector x, N_Vector w, N_Vector id) {
  return rsqrt(wsqr_sum_mask<kN>(x, w, id) / static_cast<double>(kN));
}

template <std::size_t kN>
realtype min_value(N_Vector x) {
  double min = d(x)[0];
  for (std::size_t i = 1; i < kN; ++i) {
    if (d(x)[i] < min) min = d(x)[i];
  }
  return min;
}

template <std::size_t kN>
realtype wl2_norm(N_Vector x, N_Vector w) { return rsqrt(wsqr_sum<kN>(x, w)); }

template <std::size_t kN>
realtype l1_norm(N_Vector x) {
  double sum = 0.0;
  for (std::size_t i = 0; i < kN; ++i) sum += std::fabs(d(x)[i]);
  return sum;
}

template <std::size_t kN>
void compare(realtype c, N_Vector x, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = std::fabs(d(x)[i]) >= c ? 1.0 : 0.0;
}

template <std::size_t kN>
booleantype inv_test(N_Vector x, N_Vector z) {
  booleantype no_zero = SUNTRUE;
  for (std::size_t i = 0; i < kN; ++i) {
    if (d(x)[i] == 0.0) {
      no_zero = SUNFALSE;
    } else {
      d(z)[i] = 1.0 / d(x)[i];
    }
  }
  return no_zero;
}

template <std::size_t kN>
booleantype constr_mask(N_Vector c, N_Vector x, N_Vector m) {
  bool violated = false;
  for (std::size_t i = 0; i < kN; ++i) {
    d(m)[i] = 0.0;
    const double ci = d(c)[i];
    if (ci == 0.0) continue;
    const double xc = d(x)[i] * ci;
    if ((std::fabs(ci) > 1.5 && xc <= 0.0) || (std::fabs(ci) > 0.5 && xc < 0.0)) {
      d(m)[i] = 1.0;
      violated = true;
    }
  }
  return violated ? SUNFALSE : SUNTRUE;
}

template <std::size_t kN>
realtype min_quotient(N_Vector num, N_Vector denom) {
  bool first = true;
  double min = 1.7976931348623157e308;  // SUN_BIG_REAL
  for (std::size_t i = 0; i < kN; ++i) {
    if (d(denom)[i] == 0.0) continue;
    const double q = d(num)[i] / d(denom)[i];
    min = first ? q : (min < q ? min : q);  // SUNMIN
    first = false;
  }
  return min;
}

// Fused: the generic fallbacks' order (scale, then one axpy per vector).
using Pair = double __attribute__((vector_size(16)));  // two lanes: SSE2, no FMA, lane-wise IEEE

Pair load(const double* p) {
  Pair v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

template <std::size_t kN>
int linear_combination(int nvec, realtype* c, N_Vector* X, N_Vector z) {
  {
    // The same operations in the same order, two elements per instruction,
    // accumulated in registers; abandoned (nothing written yet) if z is one of
    // the addends, which must then be read as it is updated. With an odd
    // length the last pair's second lane is the unused storage after the
    // vector's end (kMaxStates doubles, zero from construction): computed, not
    // stored.
    const double* x0 = d(X[0]).data();
    const Pair c0 = {c[0], c[0]};
    if constexpr (kN == 4) {  // the four states of (18): two named registers
      Pair lo = c0 * load(x0);
      Pair hi = c0 * load(x0 + 2);
      bool z_is_an_addend = false;
      for (int i = 1; i < nvec; ++i) {
        if (X[i] == z) {
          z_is_an_addend = true;
          break;
        }
        const double* xi = d(X[i]).data();
        const Pair ci = {c[i], c[i]};
        lo += ci * load(xi);
        hi += ci * load(xi + 2);
      }
      if (!z_is_an_addend) {
        double* zd = d(z).data();
        std::memcpy(zd, &lo, sizeof lo);
        std::memcpy(zd + 2, &hi, sizeof hi);
        return 0;
      }
    } else {
      constexpr std::size_t kPairs = (kN + 1) / 2;
      static_assert(2 * kPairs <= kMaxStates);
      std::array<Pair, kPairs> acc;
      for (std::size_t p = 0; p < kPairs; ++p) acc[p] = c0 * load(x0 + 2 * p);
      bool z_is_an_addend = false;
      for (int i = 1; i < nvec; ++i) {
        if (X[i] == z) {
          z_is_an_addend = true;
          break;
        }
        const double* xi = d(X[i]).data();
        const Pair ci = {c[i], c[i]};
        for (std::size_t p = 0; p < kPairs; ++p) acc[p] += ci * load(xi + 2 * p);
      }
      if (!z_is_an_addend) {
        std::memcpy(d(z).data(), acc.data(), kN * sizeof(double));
        return 0;
      }
    }
  }
  Data& zd = d(z);
  {
    const Data& x0 = d(X[0]);
    for (std::size_t j = 0; j < kN; ++j) zd[j] = c[0] * x0[j];
  }
  for (int i = 1; i < nvec; ++i) {
    const Data& xi = d(X[i]);
    const double ci = c[i];
    for (std::size_t j = 0; j < kN; ++j) zd[j] += ci * xi[j];
  }
  return 0;
}

template <std::size_t kN>
int scale_add_multi(int nvec, realtype* a, N_Vector x, N_Vector* Y, N_Vector* Z) {
  for (int i = 0; i < nvec; ++i) linear_sum<kN>(a[i], x, 1.0, Y[i], Z[i]);
  return 0;
}

template <std::size_t kN>
int dot_prod_multi(int nvec, N_Vector x, N_Vector* Y, realtype* dots) {
  for (int i = 0; i < nvec; ++i) dots[i] = dot_prod<kN>(x, Y[i]);
  return 0;
}

// Vector arrays: the generic fallbacks (one standard operation per vector).
template <std::size_t kN>
int linear_sum_vector_array(int nvec, realtype a, N_Vector* X, realtype b, N_Vector* Y, N_Vector* Z) {
  for (int i = 0; i < nvec; ++i) linear_sum<kN>(a, X[i], b, Y[i], Z[i]);
  return 0;
}

template <std::size_t kN>
int scale_vector_array(int nvec, realtype* c, N_Vector* X, N_Vector* Z) {
  for (int i = 0; i < nvec; ++i) scale<kN>(c[i], X[i], Z[i]);
  return 0;
}

template <std::size_t kN>
int const_vector_array(int nvec, realtype c, N_Vector* Z) {
  for (int i = 0; i < nvec; ++i) constant<kN>(c, Z[i]);
  return 0;
}

template <std::size_t kN>
int wrms_norm_vector_array(int nvec, N_Vector* X, N_Vector* W, realtype* nrm) {
  for (int i = 0; i < nvec; ++i) nrm[i] = wrms_norm<kN>(X[i], W[i]);
  return 0;
}

template <std::size_t kN>
void print_file(N_Vector x, FILE* f) {
  for (std::size_t i = 0; i < kN; ++i) std::fprintf(f, "%.17g\n", d(x)[i]);
}
template <std::size_t kN>
void print(N_Vector x) { print_file<kN>(x, stdout); }

template <std::size_t kN>
N_Vector make_state_nvector(SUNContext context) {
  N_Vector v = N_VNewEmpty(context);
  if (v == nullptr) return nullptr;
  N_Vector_Ops o = v->ops;
  o->nvgetvectorid = get_id;
  o->nvclone = clone;
  o->nvcloneempty = clone_empty;
  o->nvdestroy = destroy;
  o->nvspace = space<kN>;
  o->nvgetarraypointer = array_pointer;
  o->nvgetlength = length<kN>;
  o->nvgetlocallength = length<kN>;
  o->nvlinearsum = linear_sum<kN>;
  o->nvconst = constant<kN>;
  o->nvprod = prod<kN>;
  o->nvdiv = div<kN>;
  o->nvscale = scale<kN>;
  o->nvabs = abs_value<kN>;
  o->nvinv = inv<kN>;
  o->nvaddconst = add_const<kN>;
  o->nvdotprod = dot_prod<kN>;
  o->nvmaxnorm = max_norm<kN>;
  o->nvwrmsnorm = wrms_norm<kN>;
  o->nvwrmsnormmask = wrms_norm_mask<kN>;
  o->nvmin = min_value<kN>;
  o->nvwl2norm = wl2_norm<kN>;
  o->nvl1norm = l1_norm<kN>;
  o->nvcompare = compare<kN>;
  o->nvinvtest = inv_test<kN>;
  o->nvconstrmask = constr_mask<kN>;
  o->nvminquotient = min_quotient<kN>;
  o->nvlinearcombination = linear_combination<kN>;
  o->nvscaleaddmulti = scale_add_multi<kN>;
  o->nvdotprodmulti = dot_prod_multi<kN>;
  o->nvlinearsumvectorarray = linear_sum_vector_array<kN>;
  o->nvscalevectorarray = scale_vector_array<kN>;
  o->nvconstvectorarray = const_vector_array<kN>;
  o->nvwrmsnormvectorarray = wrms_norm_vector_array<kN>;
  o->nvdotprodlocal = dot_prod<kN>;
  o->nvmaxnormlocal = max_norm<kN>;
  o->nvminlocal = min_value<kN>;
  o->nvl1normlocal = l1_norm<kN>;
  o->nvinvtestlocal = inv_test<kN>;
  o->nvconstrmasklocal = constr_mask<kN>;
  o->nvminquotientlocal = min_quotient<kN>;
  o->nvwsqrsumlocal = wsqr_sum<kN>;
  o->nvwsqrsummasklocal = wsqr_sum_mask<kN>;
  o->nvprint = print<kN>;
  o->nvprintfile = print_file<kN>;
  v->content = new (std::nothrow) StateContent{};
  if (v->content == nullptr) {
    N_VFreeEmpty(v);
    return nullptr;
  }
  return v;
}

}  // namespace

N_Vector new_state_nvector(SUNContext context, std::size_t n) {
  switch (n) {
    case 4: return make_state_nvector<4>(context);
    case 5: return make_state_nvector<5>(context);
    case 6: return make_state_nvector<6>(context);
    case 7: return make_state_nvector<7>(context);
    case 8: return make_state_nvector<8>(context);
    default: return nullptr;
  }
}

}  // namespace ballwheel::sim::detail
