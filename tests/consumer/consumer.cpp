// An application embedding pixood through its public API only: open a model, two sessions, one image, the map.
#include <pixood/model.h>
#include <pixood/runtime.h>
#include <pixood/version.h>

#include <cstdio>
#include <vector>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: consumer MODEL.pixood\n");
    return 2;
  }
  try {
    const pixood::Model model = pixood::Model::open(argv[1]);
    pixood::SessionOptions o;
    o.threads = 1;
    pixood::Session a = model.session(o), b = model.session(o);
    const int w = 96, h = 64;
    std::vector<uint8_t> rgb(static_cast<size_t>(w * h * 3));
    for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>((i * 37) % 251);
    const pixood::ImageView view = pixood::ImageView::rgb8(rgb.data(), w, h);
    const pixood::Detection da = a.detect(view), db = b.detect(view);
    if (da.anomaly.size() != static_cast<size_t>(w * h) || da.anomaly != db.anomaly) {
      std::fprintf(stderr, "consumer: unexpected map\n");
      return 1;
    }
    float lo = 1, hi = 0;
    for (float v : da.anomaly) {
      lo = v < lo ? v : lo;
      hi = v > hi ? v : hi;
    }
    std::printf("pixood %s, %zu backends, %dx%d map in [%.3f, %.3f], %zu classes\n", pixood::version(),
                pixood::available_backends().size(), da.width, da.height, lo, hi, model.info().classes.size());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "consumer: %s\n", e.what());
    return 1;
  }
  return 0;
}
