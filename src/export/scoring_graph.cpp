// The scoring graph, in a class-major [E, P] layout (E = chosen classes) so that the per-class constants
// broadcast as [E, 1] and the scores reshape straight into [1, E, h, w] planes for the upsampling.
#include "export/scoring_graph.h"

#include <cmath>
#include <limits>

#include "core/check.h"

namespace pixood::onnx_export {

namespace {

using Attrs = std::vector<Attr>;

std::string reduce_sum_last(GraphBuilder& b, const std::string& x) {
  return b.node("ReduceSum", {x, b.constant_i64("axes", {2}, {1})}, {{"keepdims", int64_t{0}}});
}

// expm1(x) for x <= 0 in float32 without the cancellation of exp(x) − 1 near 0: a degree-8 Taylor polynomial
// above −0.5 (truncation below 1.4e-8 relative), exp(x) − 1 below.
std::string expm1_nonpositive(GraphBuilder& b, const std::string& x) {
  std::string poly = b.scalar("c", 1.0f / 40320.0f);
  double fact = 40320.0;
  for (int n = 7; n >= 1; --n) {
    fact /= (n + 1);
    poly = b.add(b.mul(x, poly), b.scalar("c", static_cast<float>(1.0 / fact)));
  }
  poly = b.mul(x, poly, "expm1_poly");
  const std::string direct = b.sub(b.node("Exp", {x}), b.scalar("one", 1.0f), "expm1_direct");
  return b.node("Where", {b.node("Greater", {x, b.scalar("c", -0.5f)}), poly, direct}, {}, "expm1");
}

// The exact variant: float32 log r per class (scoring.h ExactClassTerms), its rank in the class's log x table by a
// two-level count (block tops, then one block), and the overflow-free interpolation of NpScorer.
std::string exact_scores(GraphBuilder& b, const std::string& l, const std::string& s, const NpParams& np,
                         const std::vector<int>& classes, int64_t P) {
  const int64_t E = static_cast<int64_t>(classes.size());
  std::vector<ExactClassTerms> t;
  size_t nmax = 1;
  for (int c : classes) {
    t.push_back(exact_class_terms(np, c));
    nmax = std::max(nmax, t.back().log_x.size());
  }
  const int64_t S = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(std::sqrt(static_cast<double>(nmax)))));
  const int64_t B = (static_cast<int64_t>(nmax) + S - 1) / S, Npad = B * S;
  const float inf = std::numeric_limits<float>::infinity();
  std::vector<float> lx(static_cast<size_t>(E * Npad), inf), y(static_cast<size_t>(E * Npad), 1.0f),
      inv(static_cast<size_t>(E * Npad), 0.0f), top(static_cast<size_t>(E * B));
  std::vector<int64_t> n(static_cast<size_t>(E)), off(static_cast<size_t>(E));
  auto column = [&](auto member) {
    std::vector<float> v;
    for (const ExactClassTerms& e : t) v.push_back(e.*member);
    return b.constant("exact.term", v, {E, 1});
  };
  std::vector<float> y0(static_cast<size_t>(E)), ylast(static_cast<size_t>(E)), lx0(static_cast<size_t>(E));
  for (int64_t e = 0; e < E; ++e) {
    const ExactClassTerms& c = t[static_cast<size_t>(e)];
    const size_t ne = c.log_x.size();
    std::copy(c.log_x.begin(), c.log_x.end(), lx.begin() + e * Npad);
    std::copy(c.y.begin(), c.y.end(), y.begin() + e * Npad);
    std::copy(c.inv_seg.begin(), c.inv_seg.end(), inv.begin() + e * Npad);
    for (int64_t k = 0; k < B; ++k) top[static_cast<size_t>(e * B + k)] = lx[static_cast<size_t>(e * Npad + k * S)];
    n[static_cast<size_t>(e)] = static_cast<int64_t>(ne);
    off[static_cast<size_t>(e)] = e * Npad;
    y0[static_cast<size_t>(e)] = c.y.front();
    ylast[static_cast<size_t>(e)] = c.y.back();
    lx0[static_cast<size_t>(e)] = c.log_x.front();
  }
  // log r, inputs clamped to ±1e9 as NpScorer does.
  const std::string lim_lo = b.scalar("clip", -1e9f), lim_hi = b.scalar("clip", 1e9f);
  const std::string lc = b.node("Clip", {l, lim_lo, lim_hi}), sc = b.node("Clip", {s, lim_lo, lim_hi});
  const std::string d0 = b.sub(lc, column(&ExactClassTerms::m0), "exact.d0");
  const std::string d1 = b.sub(sc, column(&ExactClassTerms::m1), "exact.d1");
  const std::string d1sq = b.mul(d1, d1);
  auto quad = [&](float ExactClassTerms::*k, float ExactClassTerms::*w0, float ExactClassTerms::*w1) {
    const std::string u = b.sub(d0, b.mul(column(k), d1));
    return b.add(b.mul(column(w0), b.mul(u, u)), b.mul(column(w1), d1sq));
  };
  const std::string qc = quad(&ExactClassTerms::k, &ExactClassTerms::w0, &ExactClassTerms::w1);
  const std::string qo = quad(&ExactClassTerms::ko, &ExactClassTerms::wo0, &ExactClassTerms::wo1);
  const std::string lin = b.add(b.mul(column(&ExactClassTerms::g0), d0), b.mul(column(&ExactClassTerms::g1), d1));
  const std::string lr = b.add(b.add(b.mul(b.scalar("half", 0.5f), b.sub(qo, qc)), lin), column(&ExactClassTerms::c0),
                               "exact.log_ratio");  // [E, P]

  // k = #{log x <= log r}: count the block tops, then inside the one block that can hold the boundary.
  const std::string lr3 = b.reshape(lr, {E, P, 1}, "exact.log_ratio3");
  const std::string lx_flat = b.constant("exact.log_x", lx, {E * Npad});
  const std::string count_top = reduce_sum_last(
      b, b.cast(b.node("LessOrEqual", {b.constant("exact.block_tops", top, {E, 1, B}), lr3}), Elem::F32));
  const std::string i0 = b.constant_i64("i0", {0}, {}), i1 = b.constant_i64("i1", {1}, {});
  const std::string block = b.node("Max", {b.sub(b.cast(count_top, Elem::I64), i1), i0}, {}, "exact.block");
  const std::string base = b.mul(block, b.constant_i64("stride", {S}, {}), "exact.base");  // [E, P]
  std::vector<int64_t> range(static_cast<size_t>(S));
  for (int64_t k = 0; k < S; ++k) range[static_cast<size_t>(k)] = k;
  const std::string offsets = b.constant_i64("exact.offsets", off, {E, 1});
  const std::string idx = b.add(b.reshape(b.add(base, offsets), {E, P, 1}), b.constant_i64("exact.range", range, {S}));
  const std::string in_block = b.node("Gather", {lx_flat, idx}, {{"axis", int64_t{0}}}, "exact.block_values");
  const std::string count_in = reduce_sum_last(b, b.cast(b.node("LessOrEqual", {in_block, lr3}), Elem::F32));
  const std::string nn = b.constant_i64("exact.n", n, {E, 1});
  const std::string k = b.node("Min", {b.add(base, b.cast(count_in, Elem::I64)), nn}, {}, "exact.k");

  // Interpolation on segment (j, k') = (k − 1, k), clamped into the table; the ends are chosen below.
  const std::string j = b.node("Max", {b.sub(k, i1), i0});
  const std::string kk = b.node("Min", {k, b.sub(nn, i1)});
  const std::string jf = b.add(j, offsets), kf = b.add(kk, offsets);
  const std::string y_flat = b.constant("exact.y", y, {E * Npad}), inv_flat = b.constant("exact.inv_seg", inv, {E * Npad});
  auto gather = [&](const std::string& table, const std::string& index) {
    return b.node("Gather", {table, index}, {{"axis", int64_t{0}}});
  };
  const std::string lxj = gather(lx_flat, jf), lxk = gather(lx_flat, kf), yj = gather(y_flat, jf),
                    yk = gather(y_flat, kf), invj = gather(inv_flat, jf);
  const std::string em = expm1_nonpositive(b, b.node("Neg", {b.sub(lr, lxj)}));
  std::string tt = b.mul(b.mul(b.node("Exp", {b.sub(lr, lxk)}), em), invj);
  tt = b.node("Clip", {tt, b.scalar("zero", 0.0f), b.scalar("one", 1.0f)}, {}, "exact.t");
  const std::string mid = b.add(yj, b.mul(tt, b.sub(yk, yj)), "exact.mid");
  const std::string low = b.mul(b.constant("exact.y0", y0, {E, 1}),
                                b.node("Exp", {b.sub(lr, b.constant("exact.log_x0", lx0, {E, 1}))}), "exact.low");
  const std::string inner = b.node("Where", {b.node("Equal", {k, i0}), low, mid});
  return b.node("Where", {b.node("Equal", {k, nn}), b.constant("exact.y_last", ylast, {E, 1}), inner}, {},
                "exact.scores");
}

// The LUT variant: GridSample over the chosen classes' [n_sim, n_logit] planes, one batch entry per class,
// x = logit and y = sim normalised to [−1, 1] (align_corners, border padding).
std::string lut_scores(GraphBuilder& b, const std::string& l, const std::string& s, const LutGrid& g,
                       const std::vector<int>& classes, int64_t P) {
  const int64_t E = static_cast<int64_t>(classes.size());
  const size_t plane = static_cast<size_t>(g.n_sim) * static_cast<size_t>(g.n_logit);
  std::vector<float> planes;
  for (int c : classes)
    planes.insert(planes.end(), g.values.begin() + static_cast<std::ptrdiff_t>(c * plane),
                  g.values.begin() + static_cast<std::ptrdiff_t>((c + 1) * plane));
  const std::string lut = b.constant("lut.values", planes, {E, 1, g.n_sim, g.n_logit});
  auto normalised = [&](const std::string& v, double lo, double hi, const std::string& name) {
    const std::string u = b.mul(b.sub(v, b.scalar(name + ".min", static_cast<float>(lo))),
                                b.scalar(name + ".scale", static_cast<float>(2.0 / (hi - lo))));
    return b.reshape(b.sub(u, b.scalar("one", 1.0f)), {E, P, 1, 1}, name + ".grid");
  };
  const std::string grid = b.node("Concat", {normalised(l, g.logit_min, g.logit_max, "lut.logit"),
                                             normalised(s, g.sim_min, g.sim_max, "lut.sim")},
                                  {{"axis", int64_t{3}}}, "lut.grid");  // [E, P, 1, 2]
  const std::string out = b.node("GridSample", {lut, grid},
                                 {{"align_corners", int64_t{1}}, {"mode", std::string("bilinear")},
                                  {"padding_mode", std::string("border")}},
                                 "lut.sample");  // [E, 1, P, 1]
  return b.reshape(out, {E, P}, "lut.scores");
}

}  // namespace

std::string add_scoring_graph(GraphBuilder& b, const std::string& logits, const std::string& distances,
                              const NpParams& np, const ScoringGraphSpec& spec) {
  const int64_t E = static_cast<int64_t>(spec.classes.size()), C = static_cast<int64_t>(np.classes.size());
  const int64_t P = static_cast<int64_t>(spec.head_h) * spec.head_w;
  PIXOOD_CHECK(E > 0, "export: no classes selected for the anomaly map");
  for (int c : spec.classes) PIXOOD_CHECK(c >= 0 && c < C, "export: class {} out of range 0..{}", c, C - 1);
  std::vector<int64_t> idx(spec.classes.begin(), spec.classes.end());
  const std::string sel = b.constant_i64("classes", idx, {E});
  // Chosen classes only, class-major: [E, P].
  const std::string l = b.transpose(b.node("Gather", {logits, sel}, {{"axis", int64_t{1}}}, "sel_logits"), {1, 0});
  const std::string d2 = b.transpose(b.node("Gather", {distances, sel}, {{"axis", int64_t{1}}}, "sel_distances"), {1, 0});
  // sim = 1 / (1 + slope · √d²)
  const std::string sim = b.div(b.scalar("one", 1.0f),
                                b.add(b.scalar("one", 1.0f),
                                      b.mul(b.scalar("sim_slope", static_cast<float>(spec.sim_slope)), b.node("Sqrt", {d2}))),
                                "sim");
  std::string scores;
  if (spec.variant == Scoring::Lut) {
    scores = lut_scores(b, l, sim, np.lut, spec.classes, P);
  } else {
    PIXOOD_CHECK(spec.variant == Scoring::Exact, "export: scoring '{}' has no graph form (lut or exact)",
                 name(spec.variant));
    scores = exact_scores(b, l, sim, np, spec.classes, P);
  }
  // Bilinear (align_corners=False) to the image size, then 1 − max over the classes.
  const std::string planes = b.reshape(scores, {1, E, spec.head_h, spec.head_w}, "score_planes");
  const std::string up = b.node("Resize", {planes, "", "", b.constant_i64("sizes", {1, E, spec.image_h, spec.image_w}, {4})},
                                {{"mode", std::string("linear")}, {"coordinate_transformation_mode", std::string("half_pixel")}},
                                "score_maps");
  const std::string mx = b.node("ReduceMax", {up}, {{"axes", std::vector<int64_t>{1}}, {"keepdims", int64_t{0}}}, "max_score");
  const std::string a = b.sub(b.scalar("one", 1.0f), mx, "anomaly_3d");
  return b.node("Reshape", {a, b.shape_const({spec.image_h, spec.image_w})}, {}, "", "anomaly");
}

}  // namespace pixood::onnx_export
