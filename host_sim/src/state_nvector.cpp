#include "state_nvector.hpp"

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

using Data = std::array<double, 4>;
constexpr std::size_t kN = 4;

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

void space(N_Vector /*v*/, sunindextype* lrw, sunindextype* liw) {
  *lrw = static_cast<sunindextype>(kN);
  *liw = 1;
}

realtype* array_pointer(N_Vector v) { return d(v).data(); }
sunindextype length(N_Vector /*v*/) { return static_cast<sunindextype>(kN); }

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

void constant(realtype c, N_Vector z) { d(z).fill(c); }

void prod(N_Vector x, N_Vector y, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = d(x)[i] * d(y)[i];
}

void div(N_Vector x, N_Vector y, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = d(x)[i] / d(y)[i];
}

void scale(realtype c, N_Vector x, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = c * d(x)[i];
}

void abs_value(N_Vector x, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = std::fabs(d(x)[i]);
}

void inv(N_Vector x, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = 1.0 / d(x)[i];
}

void add_const(N_Vector x, realtype b, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = d(x)[i] + b;
}

realtype dot_prod(N_Vector x, N_Vector y) {
  double sum = 0.0;
  for (std::size_t i = 0; i < kN; ++i) sum += d(x)[i] * d(y)[i];
  return sum;
}

realtype max_norm(N_Vector x) {
  double max = 0.0;
  for (std::size_t i = 0; i < kN; ++i) {
    if (std::fabs(d(x)[i]) > max) max = std::fabs(d(x)[i]);
  }
  return max;
}

realtype wsqr_sum(N_Vector x, N_Vector w) {
  double sum = 0.0;
  for (std::size_t i = 0; i < kN; ++i) {
    const double p = d(x)[i] * d(w)[i];
    sum += p * p;
  }
  return sum;
}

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

realtype wrms_norm(N_Vector x, N_Vector w) { return rsqrt(wsqr_sum(x, w) / static_cast<double>(kN)); }

realtype wrms_norm_mask(N_Vector x, N_Vector w, N_Vector id) {
  return rsqrt(wsqr_sum_mask(x, w, id) / static_cast<double>(kN));
}

realtype min_value(N_Vector x) {
  double min = d(x)[0];
  for (std::size_t i = 1; i < kN; ++i) {
    if (d(x)[i] < min) min = d(x)[i];
  }
  return min;
}

realtype wl2_norm(N_Vector x, N_Vector w) { return rsqrt(wsqr_sum(x, w)); }

realtype l1_norm(N_Vector x) {
  double sum = 0.0;
  for (std::size_t i = 0; i < kN; ++i) sum += std::fabs(d(x)[i]);
  return sum;
}

void compare(realtype c, N_Vector x, N_Vector z) {
  for (std::size_t i = 0; i < kN; ++i) d(z)[i] = std::fabs(d(x)[i]) >= c ? 1.0 : 0.0;
}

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

int linear_combination(int nvec, realtype* c, N_Vector* X, N_Vector z) {
  {
    // The same operations in the same order, two elements per instruction,
    // accumulated in registers; abandoned (nothing written yet) if z is one of
    // the addends, which must then be read as it is updated.
    const double* x0 = d(X[0]).data();
    const Pair c0 = {c[0], c[0]};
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

int scale_add_multi(int nvec, realtype* a, N_Vector x, N_Vector* Y, N_Vector* Z) {
  for (int i = 0; i < nvec; ++i) linear_sum(a[i], x, 1.0, Y[i], Z[i]);
  return 0;
}

int dot_prod_multi(int nvec, N_Vector x, N_Vector* Y, realtype* dots) {
  for (int i = 0; i < nvec; ++i) dots[i] = dot_prod(x, Y[i]);
  return 0;
}

// Vector arrays: the generic fallbacks (one standard operation per vector).
int linear_sum_vector_array(int nvec, realtype a, N_Vector* X, realtype b, N_Vector* Y, N_Vector* Z) {
  for (int i = 0; i < nvec; ++i) linear_sum(a, X[i], b, Y[i], Z[i]);
  return 0;
}

int scale_vector_array(int nvec, realtype* c, N_Vector* X, N_Vector* Z) {
  for (int i = 0; i < nvec; ++i) scale(c[i], X[i], Z[i]);
  return 0;
}

int const_vector_array(int nvec, realtype c, N_Vector* Z) {
  for (int i = 0; i < nvec; ++i) constant(c, Z[i]);
  return 0;
}

int wrms_norm_vector_array(int nvec, N_Vector* X, N_Vector* W, realtype* nrm) {
  for (int i = 0; i < nvec; ++i) nrm[i] = wrms_norm(X[i], W[i]);
  return 0;
}

void print_file(N_Vector x, FILE* f) {
  for (const double v : d(x)) std::fprintf(f, "%.17g\n", v);
}
void print(N_Vector x) { print_file(x, stdout); }

}  // namespace

N_Vector new_state_nvector(SUNContext context) {
  N_Vector v = N_VNewEmpty(context);
  if (v == nullptr) return nullptr;
  N_Vector_Ops o = v->ops;
  o->nvgetvectorid = get_id;
  o->nvclone = clone;
  o->nvcloneempty = clone_empty;
  o->nvdestroy = destroy;
  o->nvspace = space;
  o->nvgetarraypointer = array_pointer;
  o->nvgetlength = length;
  o->nvgetlocallength = length;
  o->nvlinearsum = linear_sum;
  o->nvconst = constant;
  o->nvprod = prod;
  o->nvdiv = div;
  o->nvscale = scale;
  o->nvabs = abs_value;
  o->nvinv = inv;
  o->nvaddconst = add_const;
  o->nvdotprod = dot_prod;
  o->nvmaxnorm = max_norm;
  o->nvwrmsnorm = wrms_norm;
  o->nvwrmsnormmask = wrms_norm_mask;
  o->nvmin = min_value;
  o->nvwl2norm = wl2_norm;
  o->nvl1norm = l1_norm;
  o->nvcompare = compare;
  o->nvinvtest = inv_test;
  o->nvconstrmask = constr_mask;
  o->nvminquotient = min_quotient;
  o->nvlinearcombination = linear_combination;
  o->nvscaleaddmulti = scale_add_multi;
  o->nvdotprodmulti = dot_prod_multi;
  o->nvlinearsumvectorarray = linear_sum_vector_array;
  o->nvscalevectorarray = scale_vector_array;
  o->nvconstvectorarray = const_vector_array;
  o->nvwrmsnormvectorarray = wrms_norm_vector_array;
  o->nvdotprodlocal = dot_prod;
  o->nvmaxnormlocal = max_norm;
  o->nvminlocal = min_value;
  o->nvl1normlocal = l1_norm;
  o->nvinvtestlocal = inv_test;
  o->nvconstrmasklocal = constr_mask;
  o->nvminquotientlocal = min_quotient;
  o->nvwsqrsumlocal = wsqr_sum;
  o->nvwsqrsummasklocal = wsqr_sum_mask;
  o->nvprint = print;
  o->nvprintfile = print_file;
  v->content = new (std::nothrow) StateContent{};
  if (v->content == nullptr) {
    N_VFreeEmpty(v);
    return nullptr;
  }
  return v;
}

}  // namespace ballwheel::sim::detail
