// pixood::Detector: a Model and one Session.
#include "pixood/detector.h"

namespace pixood {

Detector::Detector(Model model, Session session)
    : model_(std::make_unique<Model>(std::move(model))), session_(std::make_unique<Session>(std::move(session))) {}
Detector::Detector(Detector&&) noexcept = default;
Detector& Detector::operator=(Detector&&) noexcept = default;
Detector::~Detector() = default;

Detector Detector::open(const std::string& model_path, const DetectorOptions& options) {
  Model m = Model::open(model_path);
  Session s = m.session(options);
  return Detector(std::move(m), std::move(s));
}

const ModelInfo& Detector::info() const { return model_->info(); }
const Model& Detector::model() const { return *model_; }
Session& Detector::session() { return *session_; }
const std::vector<int>& Detector::classes() const { return session_->classes(); }
void Detector::detect(const ImageView& image, Detection& out) { session_->detect(image, out); }
Detection Detector::detect(const ImageView& image) { return session_->detect(image); }

}  // namespace pixood
