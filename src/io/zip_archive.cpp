// libzip behind ZipArchive: every failure becomes a pixood::Error naming the archive and the entry.
#include "io/zip_archive.h"

#include <zip.h>

#include <filesystem>
#include <map>

#include "core/check.h"

namespace pixood {

namespace {

// Deflate cannot expand more than ~1032:1; a larger declared ratio is a forged header (a zip bomb).
constexpr uint64_t kMaxDeflateRatio = 1100;

std::string zip_error_text(int code) {
  zip_error_t err;
  zip_error_init_with_code(&err, code);
  std::string s = zip_error_strerror(&err);
  zip_error_fini(&err);
  return s;
}

}  // namespace

struct ZipArchive::Impl {
  std::string name;
  zip_t* zip = nullptr;
  uint64_t archive_bytes = 0;  // no entry's compressed data can be larger than the archive
  std::vector<std::string> names;
  std::map<std::string, zip_uint64_t> index;

  ~Impl() {
    if (zip) zip_discard(zip);
  }

  void load_names() {
    const zip_int64_t n = zip_get_num_entries(zip, 0);
    PIXOOD_CHECK(n >= 0, "cannot list the entries of zip archive '{}'", name);
    for (zip_int64_t i = 0; i < n; ++i) {
      const char* entry = zip_get_name(zip, static_cast<zip_uint64_t>(i), ZIP_FL_ENC_RAW);
      PIXOOD_CHECK(entry != nullptr, "zip archive '{}': cannot read the name of entry {}: {}", name, i,
                   zip_strerror(zip));
      std::string s(entry);
      PIXOOD_CHECK(index.emplace(s, static_cast<zip_uint64_t>(i)).second,
                   "zip archive '{}' holds the entry '{}' twice", name, s);
      names.push_back(std::move(s));
    }
  }

  zip_uint64_t locate(const std::string& entry) const {
    auto it = index.find(entry);
    PIXOOD_CHECK(it != index.end(), "zip archive '{}' has no entry '{}'", name, entry);
    return it->second;
  }

  uint64_t size_of(const std::string& entry) const {
    zip_stat_t st;
    zip_stat_init(&st);
    PIXOOD_CHECK(zip_stat_index(zip, locate(entry), 0, &st) == 0, "zip archive '{}': cannot stat entry '{}': {}",
                 name, entry, zip_strerror(zip));
    PIXOOD_CHECK((st.valid & ZIP_STAT_SIZE) && (st.valid & ZIP_STAT_COMP_SIZE) && (st.valid & ZIP_STAT_COMP_METHOD),
                 "zip archive '{}': entry '{}' has no size", name, entry);
    PIXOOD_CHECK(st.comp_size <= archive_bytes, "zip archive '{}': entry '{}' claims {} compressed bytes, more than the "
                 "{}-byte archive", name, entry, st.comp_size, archive_bytes);
    if (st.comp_method == ZIP_CM_STORE) {
      PIXOOD_CHECK(st.size == st.comp_size, "zip archive '{}': stored entry '{}' declares {} bytes but holds {}", name,
                   entry, st.size, st.comp_size);
    } else {
      PIXOOD_CHECK(st.size / kMaxDeflateRatio <= st.comp_size,
                   "zip archive '{}': entry '{}' declares {} bytes from {} compressed bytes, which is impossible",
                   name, entry, st.size, st.comp_size);
    }
    return st.size;
  }
};

ZipArchive::ZipArchive(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) { impl_->load_names(); }
ZipArchive::ZipArchive(ZipArchive&&) noexcept = default;
ZipArchive& ZipArchive::operator=(ZipArchive&&) noexcept = default;
ZipArchive::~ZipArchive() = default;

ZipArchive ZipArchive::open_file(const std::string& path) {
  auto impl = std::make_unique<Impl>();
  impl->name = path;
  int code = 0;
  impl->zip = zip_open(path.c_str(), ZIP_RDONLY | ZIP_CHECKCONS, &code);
  PIXOOD_CHECK(impl->zip != nullptr, "cannot open zip archive '{}': {}", path, zip_error_text(code));
  std::error_code ec;
  impl->archive_bytes = std::filesystem::file_size(path, ec);
  PIXOOD_CHECK(!ec, "cannot open zip archive '{}': {}", path, ec.message());
  return ZipArchive(std::move(impl));
}

ZipArchive ZipArchive::open_memory(std::span<const std::byte> bytes, const std::string& name) {
  auto impl = std::make_unique<Impl>();
  impl->name = name;
  impl->archive_bytes = bytes.size();
  zip_error_t err;
  zip_error_init(&err);
  zip_source_t* src = zip_source_buffer_create(bytes.data(), bytes.size(), 0, &err);
  if (src == nullptr) {
    const std::string msg = zip_error_strerror(&err);
    zip_error_fini(&err);
    fail("cannot open zip archive '{}': {}", name, msg);
  }
  impl->zip = zip_open_from_source(src, ZIP_RDONLY | ZIP_CHECKCONS, &err);
  if (impl->zip == nullptr) {
    zip_source_free(src);
    const std::string msg = zip_error_strerror(&err);
    zip_error_fini(&err);
    fail("cannot open zip archive '{}': {}", name, msg);
  }
  zip_error_fini(&err);
  return ZipArchive(std::move(impl));
}

const std::string& ZipArchive::name() const { return impl_->name; }
const std::vector<std::string>& ZipArchive::entry_names() const { return impl_->names; }
bool ZipArchive::contains(const std::string& entry) const { return impl_->index.count(entry) != 0; }
uint64_t ZipArchive::entry_size(const std::string& entry) const { return impl_->size_of(entry); }

std::vector<std::byte> ZipArchive::read(const std::string& entry, uint64_t max_size) const {
  const uint64_t size = entry_size(entry);
  PIXOOD_CHECK(size <= max_size, "zip archive '{}': entry '{}' is {} bytes, more than the {} allowed", name(), entry,
               size, max_size);
  std::vector<std::byte> out(static_cast<size_t>(size));
  read_into(entry, out);
  return out;
}

void ZipArchive::read_into(const std::string& entry, std::span<std::byte> out) const {
  const uint64_t size = entry_size(entry);
  PIXOOD_CHECK(size == out.size(), "zip archive '{}': entry '{}' is {} bytes, not the {} expected", name(), entry,
               size, out.size());
  zip_file_t* f = zip_fopen_index(impl_->zip, impl_->locate(entry), 0);
  PIXOOD_CHECK(f != nullptr, "zip archive '{}': cannot open entry '{}': {}", name(), entry, zip_strerror(impl_->zip));
  uint64_t got = 0;
  std::string error;
  while (got < size) {
    const zip_int64_t n = zip_fread(f, out.data() + got, size - got);
    if (n < 0) {
      error = zip_file_strerror(f);
      break;
    }
    if (n == 0) {
      error = fmt::format("it ends after {} of its {} bytes", got, size);
      break;
    }
    got += static_cast<uint64_t>(n);
  }
  if (error.empty()) {
    // Reading past the end makes libzip check the CRC and reveals data beyond the declared size.
    std::byte extra[1];
    const zip_int64_t n = zip_fread(f, extra, 1);
    if (n < 0) error = zip_file_strerror(f);
    else if (n > 0) error = fmt::format("it holds more than its declared {} bytes", size);
  }
  const int closed = zip_fclose(f);
  PIXOOD_CHECK(error.empty(), "zip archive '{}': cannot read entry '{}': {}", name(), entry, error);
  PIXOOD_CHECK(closed == 0, "zip archive '{}': cannot read entry '{}': {}", name(), entry, zip_error_text(closed));
}

}  // namespace pixood
