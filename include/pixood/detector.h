// pixood::Detector — the one-Model-one-Session convenience: open a .pixood file and detect() on images.
//
// Contract: as pixood::Model::open followed by Model::session(options) (include/pixood/model.h and session.h).
// For several threads, open one Model and make one Session per thread instead: they share the weights.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "pixood/model.h"
#include "pixood/session.h"

namespace pixood {

using DetectorOptions = SessionOptions;

class Detector {
 public:
  static Detector open(const std::string& model_path, const DetectorOptions& options = {});
  Detector(Detector&&) noexcept;
  Detector& operator=(Detector&&) noexcept;
  ~Detector();

  const ModelInfo& info() const;
  const Model& model() const;
  Session& session();
  // The classes chosen by the options (model defaults, road, all or a list).
  const std::vector<int>& classes() const;
  void detect(const ImageView& image, Detection& out);
  Detection detect(const ImageView& image);

 private:
  Detector(Model model, Session session);
  std::unique_ptr<Model> model_;
  std::unique_ptr<Session> session_;
};

}  // namespace pixood
