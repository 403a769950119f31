// Mutual information of a Parzen-window joint histogram and its derivative with respect to
// the grey-level samples (Pandey et al. 2015, eq. 3-5; the kernel density estimate with cubic
// B-spline windows as in Mattes et al., "PET-CT image registration in the chest using
// free-form deformations", IEEE TMI 2003, eq. 3 and 9).
#include <cmath>

#include "calibench/mutual_info/mutual_info.hpp"

namespace calibench::mutual_info {

namespace {

constexpr int kOffset = 2;  // bins below 0 that a window centred near 0 reaches

// Cubic B-spline and its derivative: sum_k beta(t - k) = 1 for every t.
double bspline(double t) {
  t = std::abs(t);
  if (t < 1) return 2.0 / 3.0 - t * t + 0.5 * t * t * t;
  if (t < 2) {
    const double u = 2 - t;
    return u * u * u / 6.0;
  }
  return 0.0;
}
double bspline_derivative(double t) {
  const double s = t < 0 ? -1.0 : 1.0;
  const double a = std::abs(t);
  if (a < 1) return s * (-2.0 * a + 1.5 * a * a);
  if (a < 2) {
    const double u = 2 - a;
    return -s * 0.5 * u * u;
  }
  return 0.0;
}

struct Window {
  int first = 0;  // histogram index of weight[0]
  double weight[4] = {0, 0, 0, 0};
  double derivative[4] = {0, 0, 0, 0};
};

Window window(double v) {
  Window w;
  const int k = static_cast<int>(std::floor(v));
  w.first = k - 1 + kOffset;
  for (int j = 0; j < 4; ++j) {
    const double t = v - static_cast<double>(k - 1 + j);
    w.weight[j] = bspline(t);
    w.derivative[j] = bspline_derivative(t);
  }
  return w;
}

double plogp(double p) {
  return p > 0 ? p * std::log(p) : 0.0;
}
double safe_log(double p) {
  return std::log(std::max(p, 1e-300));
}

}  // namespace

HistogramStats parzen_mutual_information(const std::vector<double>& a,
                                         const std::vector<double>& b, int bins,
                                         std::vector<double>* d_mi, std::vector<double>* d_h) {
  HistogramStats st;
  const std::size_t n = std::min(a.size(), b.size());
  if (n == 0) return st;
  const int size = bins + 2 * kOffset;
  const double hi = bins - 1;
  std::vector<double> joint(static_cast<std::size_t>(size * size), 0.0);
  std::vector<Window> wa(n), wb(n);
  const double inv_n = 1.0 / static_cast<double>(n);
  for (std::size_t i = 0; i < n; ++i) {
    wa[i] = window(std::clamp(a[i], 0.0, hi));
    wb[i] = window(std::clamp(b[i], 0.0, hi));
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k)
        joint[static_cast<std::size_t>((wa[i].first + j) * size + wb[i].first + k)] +=
            wa[i].weight[j] * wb[i].weight[k] * inv_n;
  }
  std::vector<double> pa(static_cast<std::size_t>(size), 0.0), pb(pa);
  for (int j = 0; j < size; ++j)
    for (int k = 0; k < size; ++k) {
      const double p = joint[static_cast<std::size_t>(j * size + k)];
      pa[static_cast<std::size_t>(j)] += p;
      pb[static_cast<std::size_t>(k)] += p;
    }
  double sum_joint = 0, sum_a = 0, sum_b = 0;
  for (double p : joint) sum_joint += plogp(p);
  for (double p : pa) sum_a += plogp(p);
  for (double p : pb) sum_b += plogp(p);
  st.joint_entropy = -sum_joint;
  st.entropy_a = -sum_a;
  st.entropy_b = -sum_b;
  st.mi = st.entropy_a + st.entropy_b - st.joint_entropy;
  if (d_mi == nullptr && d_h == nullptr) return st;

  // d p_jk / d b_i = beta(a_i - j) beta'(b_i - k) / n. The reflectivity marginal p_a does not
  // depend on b (partition of unity) and sum_k beta' = 0 drops the "+1" of d(p log p):
  //   d MI / d b_i = sum_jk dp_jk (log p_jk - log p_k),   d H / d b_i = -sum_jk dp_jk log p_jk.
  std::vector<double> log_joint(joint.size()), log_b(pb.size());
  for (std::size_t i = 0; i < joint.size(); ++i) log_joint[i] = safe_log(joint[i]);
  for (std::size_t i = 0; i < pb.size(); ++i) log_b[i] = safe_log(pb[i]);
  if (d_mi) d_mi->assign(n, 0.0);
  if (d_h) d_h->assign(n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    if (b[i] < 0 || b[i] > hi) continue;  // clamped: no derivative
    double g_mi = 0, g_h = 0;
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k) {
        const int row = wa[i].first + j, col = wb[i].first + k;
        const double dp = wa[i].weight[j] * wb[i].derivative[k] * inv_n;
        const double lj = log_joint[static_cast<std::size_t>(row * size + col)];
        g_mi += dp * (lj - log_b[static_cast<std::size_t>(col)]);
        g_h -= dp * lj;
      }
    if (d_mi) (*d_mi)[i] = g_mi;
    if (d_h) (*d_h)[i] = g_h;
  }
  return st;
}

}  // namespace calibench::mutual_info
