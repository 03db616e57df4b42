// Prototype training (docs/algorithm.md; the original's DiffKMeansMultiClassv2): per class K centres in whitened
// last-tap feature space, trained by "condensation" (the original's default) or plain soft k-means, then the
// valid centres, de-whitened, become the model's prototypes.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "core/tensor.h"
#include "fit/fit_types.h"

namespace pixood {

enum class KnnType { Condensation, SoftKMeans };
// "condensation" | "softkmeans"; throws naming the valid names.
KnnType parse_knn_type(std::string_view name);
std::string_view knn_type_name(KnnType type);

struct PrototypeFitOptions {
  int prototypes = 1000;        // MAX_K: centres per class before the valid-centre selection
  KnnType type = KnnType::Condensation;
  int epochs = 100;             // fit_nm_model's max_epochs
  double lr = 0.1;              // pixood.yaml OPTIMIZER.LR; AdamW with weight decay 0, cosine over the epochs
  double init_tau = 10;         // INIT_TAU
  double reset_thr = 0.5;       // DiffKMeansMultiClassv2's default (fit_nm_model does not pass the config's 1.0)
  bool reinit = true;           // KNN_REINIT: re-seed centres with small running assignment during training
  int64_t max_init_per_class = 10000;
  double temp_start = 0.5, temp_end = 2.0;  // softmax temperature, cosine-ramped over the epochs
  uint64_t seed = 42;
};

// One batch of patches with a valid label: last-tap features (not whitened) and the labels.
struct PatchBatch {
  std::vector<float> x;         // [n, D]
  std::vector<uint8_t> labels;  // [n], each < classes
};
using PatchBatchSource = std::function<void(size_t batch, PatchBatch& out)>;

// τ = sigmoid(θ / 2) · 100 + 0.01 (the original's sigmoid parametrisation, temperature 2, max 100).
double tau_from_theta(double theta);
double theta_from_tau(double tau);

// The objective of one class on whitened patches x [n, D] against its centres mu [K, D] with spreads θ [K]:
// dist_ik = s · ‖x_i − μ_k‖ (s = 100 / √D), r_i = softmax_k(−T · dist_i) over the valid centres,
//   condensation: ℓ_i = −Σ_k r_ik (−dist_ik / τ_k − log τ_k);  soft k-means: ℓ_i = Σ_k r_ik dist_ik²,
// returns mean_i ℓ_i. The gradient flows through r as well (the original does not detach it). Adds ∂/∂μ to
// grad_mu [K, D] and ∂/∂θ to grad_theta [K] (condensation only; may be null), and Σ_i r_ik to assign_sum [K]
// (may be null). Invalid centres get r = 0 and no gradient. No valid centre: returns 0.
template <class T>
T cluster_class_loss(KnnType type, const T* x, int64_t n, int64_t dim, const T* mu, const T* theta,
                     const uint8_t* valid, int64_t K, T temperature, T* grad_mu, T* grad_theta, T* assign_sum);

struct PrototypeFit {
  std::vector<Tensor> prototypes;            // per class [K_c, D] f32, de-whitened
  std::vector<int> valid_after_training;     // per class: running assignment above the threshold
  std::vector<int> valid;                    // per class: ... and nearest centre of at least one patch
  std::vector<int64_t> init_patches;         // per class: patches the centres were drawn from
  std::vector<std::string> fallbacks;        // classes that kept their most used centre because none was valid
  std::vector<double> epoch_loss;            // mean over the epoch's batches of Σ_c class loss
  int64_t resets = 0;                        // centres re-seeded during training
  std::vector<float> median, stddev;         // the whitening
};

// Trains on `batches` batches handed out by `source` (re-read every epoch). Errors name a class without patches
// (the original fails there too).
PrototypeFit fit_prototypes(size_t batches, const PatchBatchSource& source, int classes, int64_t dim,
                            const std::vector<std::string>& class_names, const PrototypeFitOptions& options,
                            const FitProgress& progress = {});

}  // namespace pixood
