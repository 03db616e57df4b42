// pixood::Model + pixood::Session on a de-saturated random model (tests/support/varied.h: maps that vary, so the
// comparisons below can fail): sessions share one prepared model; N sessions in N threads give the serial maps bit
// for bit; per-size plans are bounded by the plan cache; the image layouts agree; bad views and options are errors
// that name the API field; a session's thread count touches no other thread.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>
#include <thread>

#include "core/lru.h"
#include "core/threads.h"
#include "model/random_model.h"
#include "model/random_weights.h"
#include "pixood/model.h"
#include "pixood/runtime.h"
#include "support/test_support.h"
#include "support/varied.h"

namespace pixood {
namespace {

std::string small_model(const test::TempDir& tmp) {
  return test::write_varied_model(tmp, "m.pixood", test::small_varied_spec());
}

#if defined(__SANITIZE_ADDRESS__)
extern "C" size_t __sanitizer_get_current_allocated_bytes();  // libasan's (sanitizer/allocator_interface.h)
#endif

// The memory the process holds, in MiB: its resident set (VmRSS); under AddressSanitizer the allocator's live
// bytes instead, because ASan's quarantine keeps up to 256 MB of freed blocks resident.
double rss_mb() {
#if defined(__SANITIZE_ADDRESS__)
  return static_cast<double>(__sanitizer_get_current_allocated_bytes()) / 1048576.0;
#else
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0;
#endif
}

TEST(Session, SessionsInThreadsMatchASerialRun) {
  test::TempDir tmp;
  const Model model = Model::open(small_model(tmp));
  const std::vector<Image> images = {test::random_image(112, 56, 1), test::random_image(90, 130, 2),
                                     test::random_image(200, 100, 3)};
  for (Precision precision : {Precision::FP32, Precision::BF16}) {
    SessionOptions o;
    o.precision = precision;
    o.threads = 1;
    std::vector<std::vector<float>> serial;
    {
      Session s = model.session(o);
      for (const Image& img : images) serial.push_back(s.detect(img).anomaly);
    }
    for (const auto& map : serial) ASSERT_TRUE(test::varied(map)) << name(precision);
    const size_t weights = model.prepared_bytes();
    constexpr int kThreads = 4;
    std::vector<std::vector<std::vector<float>>> got(kThreads);
    std::vector<std::thread> threads;
    for (int t = 0; t < kThreads; ++t) {
      threads.emplace_back([&, t] {
        Session s = model.session(o);
        // Each thread walks the images in its own order, twice (the second pass replays the plans).
        for (int pass = 0; pass < 2; ++pass)
          for (size_t k = 0; k < images.size(); ++k) {
            const size_t i = (k + static_cast<size_t>(t)) % images.size();
            got[static_cast<size_t>(t)].push_back(s.detect(images[i]).anomaly);
          }
      });
    }
    for (auto& th : threads) th.join();
    for (int t = 0; t < kThreads; ++t)
      for (size_t k = 0; k < got[static_cast<size_t>(t)].size(); ++k) {
        const size_t i = (k % images.size() + static_cast<size_t>(t)) % images.size();
        ASSERT_EQ(got[static_cast<size_t>(t)][k], serial[i]) << name(precision) << " thread " << t << " frame " << k;
      }
    // The four sessions prepared nothing more: one copy of the weights per (backend, precision).
    EXPECT_EQ(model.prepared_bytes(), weights);
  }
}

TEST(Session, SecondSessionSharesTheWeights) {
  test::TempDir tmp;
  const Model model = Model::open(small_model(tmp));
  EXPECT_EQ(model.prepared_bytes(), 0u);  // nothing prepared before a session asks
  Session a = model.session();
  const size_t one = model.prepared_bytes();
  EXPECT_GT(one, 0u);
  Session b = model.session();
  EXPECT_EQ(model.prepared_bytes(), one);
  SessionOptions bf;
  bf.precision = Precision::BF16;
  Session c = model.session(bf);
  EXPECT_GT(model.prepared_bytes(), one);  // another precision is another preparation
  const Image img = test::random_image(112, 56, 4);
  const std::vector<float> map = a.detect(img).anomaly;
  ASSERT_TRUE(test::varied(map));
  EXPECT_EQ(b.detect(img).anomaly, map);
  EXPECT_GT(a.memory_bytes(), 0u);
  EXPECT_EQ(c.plan_stats().plans, 0u);
}

TEST(Session, ManySizesStayWithinThePlanCache) {
  test::TempDir tmp;
  const Model model = Model::open(small_model(tmp));
  SessionOptions o;
  o.plans.max_plans = 3;
  Session s = model.session(o);
  Detection d;
  double rss_after_warmup = 0;
  size_t largest_plan = 0;
  constexpr int kSizes = 60;
  for (int i = 0; i < kSizes; ++i) {
    const Image img = test::random_image(100 + 7 * i, 60 + 3 * (i % 17), static_cast<uint64_t>(i));
    s.detect(img, d);
    largest_plan = std::max(largest_plan, s.memory_bytes());
    if (i == 9) rss_after_warmup = rss_mb();
    const PlanStats st = s.plan_stats();
    ASSERT_LE(st.plans, 3u);
    ASSERT_EQ(st.built, static_cast<uint64_t>(i + 1));
  }
  const PlanStats st = s.plan_stats();
  EXPECT_EQ(st.evicted, static_cast<uint64_t>(kSizes - 3));
  EXPECT_LE(s.memory_bytes(), largest_plan);
  // Fifty more sizes after the warm-up: memory stays near the plan cache's bound (three plans of a few MB here),
  // not 60 sizes' worth.
  const double growth = rss_mb() - rss_after_warmup;
  std::printf("memory after 10 sizes %.1f MB, after %d sizes %.1f MB (growth %.1f MB; plans now %.1f MB)\n",
              rss_after_warmup, kSizes, rss_after_warmup + growth, growth, s.memory_bytes() / 1048576.0);
  EXPECT_LT(growth, 40.0);
  // A size seen before and kept is reused, not rebuilt.
  const uint64_t built = st.built;
  s.detect(test::random_image(100 + 7 * (kSizes - 1), 60 + 3 * ((kSizes - 1) % 17), 1), d);
  EXPECT_EQ(s.plan_stats().built, built);
}

// The byte budget: a set max_bytes bounds the kept plans (the one in use excepted); the default (0) is half the
// prepared weights, at least 64 MiB (core/lru.h plan_byte_budget).
TEST(Session, KeptPlansStayWithinTheByteBudget) {
  test::TempDir tmp;
  const Model model = Model::open(small_model(tmp));
  Session probe = model.session();
  probe.detect(test::random_image(120, 60, 1));
  const size_t one = probe.plan_stats().bytes;
  SessionOptions o;
  o.plans.max_bytes = one * 5 / 2;  // room for about two plans of that size
  Session s = model.session(o);
  for (int i = 0; i < 12; ++i) {
    s.detect(test::random_image(120 + 8 * i, 60 + 4 * i, static_cast<uint64_t>(i)));
    const PlanStats st = s.plan_stats();
    ASSERT_TRUE(st.bytes <= o.plans.max_bytes || st.plans == 1) << st.bytes << " bytes in " << st.plans << " plans";
  }
  EXPECT_GT(s.plan_stats().evicted, 0u);
  EXPECT_EQ(plan_byte_budget(0, model.prepared_bytes()), std::max<size_t>(model.prepared_bytes() / 2, 64u << 20));
  EXPECT_EQ(plan_byte_budget(12345, model.prepared_bytes()), 12345u);
}

TEST(Session, Rgb8AndPlanarInputsGiveTheSameMap) {
  test::TempDir tmp;
  const Model model = Model::open(small_model(tmp));
  Session s = model.session();
  const int W = 131, H = 67;
  std::vector<uint8_t> rgb(static_cast<size_t>(W * H * 3));
  Rng rng(5);
  for (uint8_t& v : rgb) v = static_cast<uint8_t>(rng.uniform() * 256);
  Image planar;
  planar.width = W;
  planar.height = H;
  planar.planes.resize(rgb.size());
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < W * H; ++i)
      planar.planes[static_cast<size_t>(c * W * H + i)] = static_cast<float>(rgb[static_cast<size_t>(3 * i + c)]) / 255.0f;
  const Detection a = s.detect(ImageView::rgb8(rgb.data(), W, H));
  const Detection b = s.detect(planar);
  ASSERT_TRUE(test::varied(b.anomaly));
  EXPECT_EQ(a.anomaly, b.anomaly);
  // The channel order matters: the same bytes read as BGR give another map.
  Image swapped = planar;
  std::copy_n(planar.planes.begin(), W * H, swapped.planes.begin() + 2 * W * H);
  std::copy_n(planar.planes.begin() + 2 * W * H, W * H, swapped.planes.begin());
  EXPECT_GT(test::compare(s.detect(swapped).anomaly, b.anomaly).max_abs, 1e-3);
  // A padded row stride reads the same pixels.
  std::vector<uint8_t> padded(static_cast<size_t>((3 * W + 9) * H));
  for (int y = 0; y < H; ++y)
    std::copy_n(rgb.begin() + y * 3 * W, 3 * W, padded.begin() + y * (3 * W + 9));
  EXPECT_EQ(s.detect(ImageView::rgb8(padded.data(), W, H, 3 * W + 9)).anomaly, a.anomaly);
}

TEST(Session, BadViewsAndOptionsAreErrors) {
  test::TempDir tmp;
  const Model model = Model::open(small_model(tmp));
  Session s = model.session();
  std::vector<uint8_t> px(30);
  test::expect_error([&] { s.detect(ImageView::rgb8(nullptr, 10, 1)); }, "no data");
  test::expect_error([&] { s.detect(ImageView::rgb8(px.data(), 0, 1)); }, "empty");
  test::expect_error([&] { s.detect(ImageView::rgb8(px.data(), 10, 1, 20)); }, "row stride 20");
  Image bad;
  bad.width = 4;
  bad.height = 4;
  bad.planes.resize(7);
  test::expect_error([&] { s.detect(bad); }, "expected 3 planes");
  Image nan_image = test::random_image(20, 10, 7);
  nan_image.planes[2 * 200 + 3 * 20 + 5] = std::nanf("");
  test::expect_error([&] { s.detect(nan_image); }, "channel 2, pixel (5, 3) is not finite");
  SessionOptions o;
  o.threads = -1;
  test::expect_error([&] { model.session(o); }, "SessionOptions::threads");
  o = {};
  o.plans.max_plans = 0;
  test::expect_error([&] { model.session(o); }, "max_plans");
  o = {};
  o.classes = ClassSelection::parse("class0,banana");
  test::expect_error([&] { model.session(o); }, "'banana'");
  o = {};
  o.backend = BackendKind::Ref;
  o.precision = Precision::BF16;
  test::expect_error([&] { model.session(o); }, "ref backend does not compute in bf16");
}

// The embedded backbone is read again when a (backend, precision) is first prepared: a file replaced since
// Model::open must be refused, not paired with the opened head. Rewriting the same model is still accepted.
TEST(Session, EmbeddedBackboneChangedSinceOpenIsRefused) {
  test::TempDir tmp;
  RandomModelSpec spec = test::small_varied_spec();
  const std::string path = test::write_varied_model(tmp, "m.pixood", spec);
  const Model same = Model::open(path);
  test::write_varied_model(tmp, "m.pixood", spec);  // the same bytes again
  EXPECT_NO_THROW(same.session({}));
  const Model model = Model::open(path);
  spec.seed += 1;  // another random backbone of the same shape
  test::write_varied_model(tmp, "m.pixood", spec);
  test::expect_error([&] { model.session({}); }, "the embedded backbone differs from the one Model::open read");
}

TEST(Session, ThreadCountIsPerCall) {
  test::TempDir tmp;
  const Model model = Model::open(small_model(tmp));
  const int before = max_thread_count();
  SessionOptions o;
  o.threads = 1;
  Session s = model.session(o);
  s.detect(test::random_image(112, 56, 6));
  EXPECT_EQ(max_thread_count(), before);  // restored after the call
}

}  // namespace
}  // namespace pixood
