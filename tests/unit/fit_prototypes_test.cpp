// Prototype training on synthetic clusters: centres land on the clusters, the valid-centre selection drops the
// unused ones, de-whitening restores the feature scale, both objectives, the no-patch error.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "fit/prototype_fit.h"
#include "model/random_weights.h"
#include "pixood/error.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;

constexpr int64_t kDim = 8;

// Class c has three tight clusters around centre(c, j) = 10·(c + 1)·e_j + 3 (in every channel), σ = 0.3.
std::vector<float> centre(int c, int j) {
  std::vector<float> v(kDim, 3.0f);
  v[static_cast<size_t>(j)] += 10.0f * static_cast<float>(c + 1);
  return v;
}

PatchBatchSource clusters(int classes, size_t batches, int64_t per_batch) {
  return [=](size_t b, PatchBatch& pb) {
    Rng rng(100 + b);
    pb.x.clear();
    pb.labels.clear();
    for (int64_t i = 0; i < per_batch; ++i) {
      const int c = static_cast<int>(rng.next() % static_cast<uint64_t>(classes));
      const std::vector<float> m = centre(c, static_cast<int>(rng.next() % 3));
      for (int64_t d = 0; d < kDim; ++d) pb.x.push_back(m[static_cast<size_t>(d)] + 0.3f * static_cast<float>(rng.normal()));
      pb.labels.push_back(static_cast<uint8_t>(c));
    }
  };
}

double nearest(const Tensor& protos, const std::vector<float>& v) {
  double best = 1e30;
  for (int64_t k = 0; k < protos.dim(0); ++k) {
    double s = 0;
    for (int64_t d = 0; d < kDim; ++d) {
      const double e = protos.data_as<float>()[k * kDim + d] - v[static_cast<size_t>(d)];
      s += e * e;
    }
    best = std::min(best, std::sqrt(s));
  }
  return best;
}

void fit_and_check(KnnType type) {
  PrototypeFitOptions o;
  o.type = type;
  o.prototypes = 12;
  o.epochs = 15;
  o.seed = 3;
  const PrototypeFit f = fit_prototypes(4, clusters(2, 4, 300), 2, kDim, {"a", "b"}, o);
  ASSERT_EQ(f.prototypes.size(), 2u);
  for (int c = 0; c < 2; ++c) {
    const Tensor& p = f.prototypes[static_cast<size_t>(c)];
    EXPECT_EQ(p.dim(1), kDim);
    EXPECT_EQ(p.dim(0), f.valid[static_cast<size_t>(c)]);
    EXPECT_GE(f.valid[static_cast<size_t>(c)], 3);
    EXPECT_LE(f.valid[static_cast<size_t>(c)], f.valid_after_training[static_cast<size_t>(c)]);
    // Every cluster of the class has a prototype within ~2σ·√D of its centre (in the original feature scale).
    for (int j = 0; j < 3; ++j) EXPECT_LT(nearest(p, centre(c, j)), 1.5) << "class " << c << " cluster " << j;
  }
  EXPECT_EQ(f.epoch_loss.size(), 15u);
  EXPECT_TRUE(std::isfinite(f.epoch_loss.back()));
  EXPECT_TRUE(f.fallbacks.empty());
}

TEST(PrototypeFit, CondensationFindsTheClusters) { fit_and_check(KnnType::Condensation); }
TEST(PrototypeFit, SoftKMeansFindsTheClusters) { fit_and_check(KnnType::SoftKMeans); }

TEST(PrototypeFit, DeterministicForASeed) {
  PrototypeFitOptions o;
  o.prototypes = 5;
  o.epochs = 4;
  const PrototypeFit a = fit_prototypes(3, clusters(2, 3, 200), 2, kDim, {"a", "b"}, o);
  const PrototypeFit b = fit_prototypes(3, clusters(2, 3, 200), 2, kDim, {"a", "b"}, o);
  for (size_t c = 0; c < 2; ++c) {
    ASSERT_EQ(a.prototypes[c].shape(), b.prototypes[c].shape());
    EXPECT_EQ(std::memcmp(a.prototypes[c].data(), b.prototypes[c].data(), a.prototypes[c].nbytes()), 0);
  }
  EXPECT_EQ(a.epoch_loss, b.epoch_loss);
}

TEST(PrototypeFit, ReseedsStarvedCentres) {
  // Many centres for one tight cluster: most starve and get re-seeded, and only a few end up valid.
  PrototypeFitOptions o;
  o.prototypes = 40;
  o.epochs = 12;
  const PatchBatchSource one = [](size_t b, PatchBatch& pb) {
    Rng rng(7 + b);
    pb.x.clear();
    pb.labels.assign(100, 0);
    for (int i = 0; i < 100; ++i)
      for (int64_t d = 0; d < kDim; ++d) pb.x.push_back(static_cast<float>(rng.normal()) * 0.1f + (d == 0 ? 5.0f : 0.0f));
  };
  const PrototypeFit f = fit_prototypes(4, one, 1, kDim, {"only"}, o);
  EXPECT_GT(f.resets, 0);
  EXPECT_LT(f.valid[0], 40);
  EXPECT_GE(f.valid[0], 1);
}

TEST(PrototypeFit, NamesAClassWithoutPatches) {
  PrototypeFitOptions o;
  o.prototypes = 3;
  o.epochs = 1;
  try {
    fit_prototypes(2, clusters(2, 2, 50), 3, kDim, {"road", "grass", "sky"}, o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("class 2 'sky' has no training patches"));
  }
  EXPECT_THROW(parse_knn_type("kmeans"), Error);
  EXPECT_EQ(parse_knn_type("softkmeans"), KnnType::SoftKMeans);
}

}  // namespace
}  // namespace pixood
