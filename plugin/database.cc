#include "plugin/database.h"

#include <fcntl.h>
#include <sqlite3.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <numeric>
#include <set>
#include <unordered_map>
#include <unordered_set>

#include "calib/util/check.h"
#include "plugin/camera_models.h"

namespace quarch {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------
// Files.

bool PathExists(const std::string& path) {
  std::error_code ec;
  return fs::exists(fs::symlink_status(path, ec)) || fs::exists(path, ec);
}

int64_t FileSizeOrMinusOne(const std::string& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  return ec ? -1 : static_cast<int64_t>(size);
}

bool FilesIdentical(const std::string& a, const std::string& b) {
  const int64_t size_a = FileSizeOrMinusOne(a), size_b = FileSizeOrMinusOne(b);
  if (size_a < 0 || size_a != size_b) return false;
  std::ifstream fa(a, std::ios::binary), fb(b, std::ios::binary);
  if (!fa || !fb) return false;
  std::vector<char> ba(1 << 20), bb(1 << 20);
  while (true) {
    fa.read(ba.data(), ba.size());
    fb.read(bb.data(), bb.size());
    const std::streamsize na = fa.gcount(), nb = fb.gcount();
    if (na != nb) return false;
    if (na == 0) return !fa.bad() && !fb.bad();
    if (std::memcmp(ba.data(), bb.data(), na) != 0) return false;
  }
}

uint32_t BigEndian32(const unsigned char* p) {
  return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | p[3];
}

// Checks that path is an existing, complete SQLite file before SQLite sees it
// (SQLite would treat an empty file as an empty database and report a
// truncated one only when it reaches the missing pages).
void CheckSqliteFile(const std::string& path) {
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (ec || !fs::exists(status)) {
    throw InputError(StrCat("database not found: ", path));
  }
  if (!fs::is_regular_file(status)) {
    throw InputError(StrCat("database is not a regular file: ", path));
  }
  const int64_t size = FileSizeOrMinusOne(path);
  std::ifstream file(path, std::ios::binary);
  if (!file || size < 0) throw InputError(StrCat("cannot read database file: ", path));
  if (size == 0) throw InputError(StrCat("database file is empty: ", path));
  unsigned char header[100];
  file.read(reinterpret_cast<char*>(header), std::min<int64_t>(size, 100));
  static const char kMagic[16] = "SQLite format 3";  // 15 chars + '\0'
  if (size < 16 || std::memcmp(header, kMagic, 16) != 0) {
    throw InputError(StrCat("not an SQLite database (bad header): ", path));
  }
  if (size < 100) {
    throw InputError(StrCat("truncated SQLite database (", size,
                            " bytes, shorter than the 100-byte header): ", path));
  }
  int64_t page_size = (int64_t(header[16]) << 8) | header[17];
  if (page_size == 1) page_size = 65536;
  if (page_size < 512 || page_size > 65536 || (page_size & (page_size - 1)) != 0) {
    throw InputError(StrCat("corrupt SQLite database (page size ", page_size, "): ", path));
  }
  // The in-header database size is valid when the change counter equals the
  // version-valid-for number (SQLite file format, section 1.3.7).
  const uint32_t page_count = BigEndian32(header + 28);
  if (page_count > 0 && BigEndian32(header + 24) == BigEndian32(header + 92)) {
    const int64_t expected = int64_t(page_count) * page_size;
    if (size < expected) {
      throw InputError(StrCat("truncated SQLite database (the header says ", page_count,
                              " pages of ", page_size, " bytes = ", expected,
                              " bytes, the file has ", size, "): ", path));
    }
  }
  if (size % page_size != 0) {
    throw InputError(StrCat("truncated or corrupt SQLite database (", size,
                            " bytes is not a multiple of the page size ", page_size,
                            "): ", path));
  }
}

// Puts tmp at dst without ever replacing an existing dst: a hard link (atomic
// and exclusive), or a rename after checking dst is free where the file
// system has no hard links.
bool LinkExclusive(const std::string& tmp, const std::string& dst, std::string* error) {
  if (::link(tmp.c_str(), dst.c_str()) == 0) {
    std::error_code ec;
    fs::remove(tmp, ec);
    return true;
  }
  const int e = errno;
  if (e == EPERM || e == ENOTSUP || e == EOPNOTSUPP || e == EXDEV || e == ENOSYS) {
    if (PathExists(dst)) {
      *error = std::strerror(EEXIST);
      return false;
    }
    if (std::rename(tmp.c_str(), dst.c_str()) == 0) return true;
    *error = std::strerror(errno);
    return false;
  }
  *error = std::strerror(e);
  return false;
}

std::string UriEscape(const std::string& path) {
  static const char kHex[] = "0123456789ABCDEF";
  std::string out;
  for (unsigned char c : path) {
    if (std::isalnum(c) || c == '/' || c == '.' || c == '_' || c == '-' || c == '~') {
      out += static_cast<char>(c);
    } else {
      out += '%';
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  return out;
}

// ---------------------------------------------------------------------------
// SQLite RAII.

[[noreturn]] void ThrowSqlite(sqlite3* db, int rc, const std::string& context) {
  std::string what = db != nullptr ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
  const int primary = rc & 0xff;
  std::string kind;
  if (primary == SQLITE_CORRUPT) kind = " (the file is corrupt)";
  if (primary == SQLITE_NOTADB) kind = " (not an SQLite database)";
  throw InputError(StrCat(context, ": SQLite error: ", what, kind));
}

class Sqlite {
 public:
  // Opens an existing file; never creates one.
  Sqlite(const std::string& path, bool read_write) : path_(path) {
    CheckSqliteFile(path);
    int flags = SQLITE_OPEN_URI | SQLITE_OPEN_NOMUTEX;
    std::string uri = "file:" + UriEscape(path);
    if (read_write) {
      flags |= SQLITE_OPEN_READWRITE;
    } else {
      flags |= SQLITE_OPEN_READONLY;
      uri += "?mode=ro";
      // Without any companion file no other connection is open (a WAL
      // connection keeps -wal and -shm) and there is nothing to recover, so
      // the file can be read as immutable: SQLite then creates no -wal/-shm.
      if (!PathExists(path + "-wal") && !PathExists(path + "-shm") &&
          !PathExists(path + "-journal")) {
        uri += "&immutable=1";
      }
    }
    const int rc = sqlite3_open_v2(uri.c_str(), &db_, flags, nullptr);
    if (rc != SQLITE_OK) {
      std::string msg = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
      if (db_) sqlite3_close_v2(db_);
      db_ = nullptr;
      throw InputError(StrCat("cannot open database ", path, ": ", msg));
    }
    sqlite3_extended_result_codes(db_, 1);
    sqlite3_busy_timeout(db_, 5000);
  }
  ~Sqlite() {
    if (db_ != nullptr) sqlite3_close_v2(db_);
  }
  Sqlite(const Sqlite&) = delete;
  Sqlite& operator=(const Sqlite&) = delete;

  sqlite3* get() const { return db_; }
  const std::string& path() const { return path_; }

  void Exec(const std::string& sql, const std::string& context) {
    char* err = nullptr;
    const int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err);
    if (rc != SQLITE_OK) {
      std::string msg = err ? err : sqlite3_errstr(rc);
      sqlite3_free(err);
      std::string kind;
      if ((rc & 0xff) == SQLITE_CORRUPT) kind = " (the file is corrupt)";
      if ((rc & 0xff) == SQLITE_NOTADB) kind = " (not an SQLite database)";
      throw InputError(StrCat(context, ": SQLite error: ", msg, kind));
    }
  }

 private:
  std::string path_;
  sqlite3* db_ = nullptr;
};

// A fresh database (only WriteNewDatabase creates files).
class SqliteNew {
 public:
  explicit SqliteNew(const std::string& path) {
    const int rc = sqlite3_open_v2(path.c_str(), &db_,
                                   SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr);
    if (rc != SQLITE_OK) {
      std::string msg = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
      if (db_) sqlite3_close_v2(db_);
      db_ = nullptr;
      throw InputError(StrCat("cannot create database ", path, ": ", msg));
    }
    sqlite3_extended_result_codes(db_, 1);
  }
  ~SqliteNew() { Close(); }
  void Close() {
    if (db_ != nullptr) sqlite3_close_v2(db_);
    db_ = nullptr;
  }
  sqlite3* get() const { return db_; }
  void Exec(const std::string& sql, const std::string& context) {
    char* err = nullptr;
    const int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err);
    if (rc != SQLITE_OK) {
      std::string msg = err ? err : sqlite3_errstr(rc);
      sqlite3_free(err);
      throw InputError(StrCat(context, ": SQLite error: ", msg));
    }
  }

 private:
  sqlite3* db_ = nullptr;
};

class Statement {
 public:
  Statement(sqlite3* db, const std::string& sql, std::string context)
      : db_(db), context_(std::move(context)) {
    const int rc = sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt_, nullptr);
    if (rc != SQLITE_OK) ThrowSqlite(db, rc, context_);
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  // True when a row is available, false when done.
  bool Step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    ThrowSqlite(db_, rc, context_);
  }
  void Reset() {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
  void BindInt64(int i, int64_t v) { Check(sqlite3_bind_int64(stmt_, i, v)); }
  void BindText(int i, const std::string& v) {
    Check(sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
  }
  void BindBlob(int i, const void* data, size_t bytes) {
    if (bytes > static_cast<size_t>(std::numeric_limits<int>::max())) {
      throw InputError(StrCat(context_, ": blob of ", bytes, " bytes is too large"));
    }
    if (bytes == 0 || data == nullptr) {
      Check(sqlite3_bind_null(stmt_, i));
    } else {
      Check(sqlite3_bind_blob(stmt_, i, data, static_cast<int>(bytes), SQLITE_STATIC));
    }
  }
  void BindNull(int i) { Check(sqlite3_bind_null(stmt_, i)); }

  int Type(int i) const { return sqlite3_column_type(stmt_, i); }
  int64_t Int64(int i) const { return sqlite3_column_int64(stmt_, i); }
  const void* Blob(int i) const { return sqlite3_column_blob(stmt_, i); }
  int Bytes(int i) const { return sqlite3_column_bytes(stmt_, i); }
  std::string Text(int i) const {
    const unsigned char* t = sqlite3_column_text(stmt_, i);
    return t ? std::string(reinterpret_cast<const char*>(t), sqlite3_column_bytes(stmt_, i))
             : std::string();
  }
  int64_t Changes() const { return sqlite3_changes(db_); }

 private:
  void Check(int rc) {
    if (rc != SQLITE_OK) ThrowSqlite(db_, rc, context_);
  }
  sqlite3* db_;
  std::string context_;
  sqlite3_stmt* stmt_ = nullptr;
};

const char* TypeName(int type) {
  switch (type) {
    case SQLITE_INTEGER: return "INTEGER";
    case SQLITE_FLOAT: return "REAL";
    case SQLITE_TEXT: return "TEXT";
    case SQLITE_BLOB: return "BLOB";
    case SQLITE_NULL: return "NULL";
  }
  return "?";
}

// Names a row ("table 'T', row image_id=5") only on the error path: no
// string is built per row.
struct Row {
  const char* table;
  const char* id_name = nullptr;  // nullptr: the row is named by its index
  int64_t index = 0;
  int64_t id = 0;
  bool is_pair = false;
  int64_t image_id1 = 0, image_id2 = 0;

  void SetId(const char* name, int64_t value) {
    id_name = name;
    id = value;
  }
  [[noreturn]] void Fail(const std::string& problem) const {
    std::string name = id_name ? StrCat(id_name, "=", id) : StrCat("#", index);
    if (is_pair) name += StrCat(" (images ", image_id1, ", ", image_id2, ")");
    throw InputError(StrCat("table '", table, "', row ", name, ": ", problem));
  }
};

int64_t RequireInteger(const Statement& s, int col, const char* column, const Row& row) {
  if (s.Type(col) != SQLITE_INTEGER) {
    row.Fail(StrCat("column ", column, " is ", TypeName(s.Type(col)), ", expected INTEGER"));
  }
  return s.Int64(col);
}

// A BLOB or NULL column's size in bytes (NULL: 0).
int64_t BlobBytes(const Statement& s, int col, const char* column, const Row& row) {
  const int type = s.Type(col);
  if (type == SQLITE_NULL) return 0;
  if (type != SQLITE_BLOB) {
    row.Fail(StrCat("column ", column, " is ", TypeName(type), ", expected BLOB"));
  }
  return s.Bytes(col);
}

// rows * cols * elem == bytes, without overflow.
bool BlobSizeMatches(int64_t rows, int64_t cols, int64_t elem, int64_t bytes) {
  if (rows < 0 || cols < 0) return false;
  if (rows == 0 || cols == 0) return bytes == 0;
  const int64_t limit = std::numeric_limits<int64_t>::max() / elem;
  if (cols > limit || rows > limit / cols) return false;
  return rows * cols * elem == bytes;
}

std::string BlobSizeProblem(const char* what, int64_t rows, int64_t cols, int64_t elem,
                            int64_t bytes) {
  // Printed with 128-bit arithmetic where it would overflow.
  const __int128 expected = static_cast<__int128>(rows) * cols * elem;
  std::string expected_text;
  if (expected >= 0 && expected <= std::numeric_limits<int64_t>::max()) {
    expected_text = std::to_string(static_cast<int64_t>(expected));
  } else {
    expected_text = "more than 2^63";
  }
  return StrCat(what, " blob has ", bytes, " bytes, expected rows * cols * ", elem, " = ",
                rows, " * ", cols, " * ", elem, " = ", expected_text);
}

// ---------------------------------------------------------------------------
// Schema.

struct Schema {
  DatabaseSchemaVersion version = DatabaseSchemaVersion::kColmap3;
  int64_t user_version = 0;
  std::set<std::string> tables;
};

Schema ReadSchema(sqlite3* db) {
  Schema schema;
  {
    Statement s(db, "SELECT name FROM sqlite_master WHERE type = 'table'", "reading the schema");
    while (s.Step()) schema.tables.insert(s.Text(0));
  }
  {
    Statement s(db, "PRAGMA user_version", "reading the schema");
    if (s.Step()) schema.user_version = s.Int64(0);
  }
  for (const char* table :
       {"cameras", "images", "keypoints", "matches", "two_view_geometries"}) {
    if (!schema.tables.count(table)) {
      throw InputError(StrCat("not a COLMAP database: missing table '", table, "'"));
    }
  }
  schema.version = (schema.tables.count("rigs") || schema.tables.count("frames"))
                       ? DatabaseSchemaVersion::kColmap4
                       : DatabaseSchemaVersion::kColmap3;
  return schema;
}

void QuickCheck(sqlite3* db) {
  Statement s(db, "PRAGMA quick_check", "checking the database's integrity");
  std::string problems;
  int n = 0;
  while (s.Step()) {
    const std::string line = s.Text(0);
    if (line == "ok") continue;
    if (n++ < 3) problems += (problems.empty() ? "" : "; ") + line;
  }
  if (n > 0) {
    throw InputError(StrCat("the database file is corrupt (SQLite quick_check: ", problems,
                            n > 3 ? "; ..." : "", ")"));
  }
}

// ---------------------------------------------------------------------------
// Tables.

std::vector<DatabaseCamera> ReadCameras(sqlite3* db, const Schema& schema) {
  Statement s(db,
              "SELECT camera_id, model, width, height, params, prior_focal_length "
              "FROM cameras ORDER BY camera_id",
              "table 'cameras'");
  std::vector<DatabaseCamera> cameras;
  std::unordered_set<int64_t> ids;
  int64_t index = 0;
  while (s.Step()) {
    Row row{"cameras"};
    row.index = index++;
    DatabaseCamera camera;
    camera.camera_id = RequireInteger(s, 0, "camera_id", row);
    row.SetId("camera_id", camera.camera_id);
    if (camera.camera_id < 0 || camera.camera_id > std::numeric_limits<uint32_t>::max() - 1) {
      row.Fail("camera_id out of range");
    }
    if (!ids.insert(camera.camera_id).second) row.Fail("duplicate camera_id");
    const int64_t model = RequireInteger(s, 1, "model", row);
    const CameraModelInfo* info =
        (model >= 0 && model <= 1000) ? FindCameraModel(static_cast<int>(model)) : nullptr;
    if (info == nullptr) {
      row.Fail(StrCat("unknown camera model id ", model, " (known: 0-",
                      CameraModels().size() - 1, ")"));
    }
    if (schema.version == DatabaseSchemaVersion::kColmap3 && !info->in_colmap_3_8) {
      row.Fail(StrCat("camera model ", info->name, " (id ", model,
                      ") is COLMAP 4.x only, but this is a COLMAP 3.x database"));
    }
    camera.model_id = static_cast<int>(model);
    camera.width = RequireInteger(s, 2, "width", row);
    camera.height = RequireInteger(s, 3, "height", row);
    if (camera.width <= 0 || camera.height <= 0) {
      row.Fail(StrCat("bad image size ", camera.width, " x ", camera.height));
    }
    const int64_t bytes = BlobBytes(s, 4, "params", row);
    if (bytes != 8 * int64_t(info->num_params)) {
      row.Fail(StrCat("params blob has ", bytes, " bytes, expected 8 * ", info->num_params,
                      " = ", 8 * info->num_params, " for camera model ", info->name));
    }
    camera.params.resize(info->num_params);
    std::memcpy(camera.params.data(), s.Blob(4), bytes);
    for (int i = 0; i < info->num_params; ++i) {
      if (!std::isfinite(camera.params[i])) {
        row.Fail(StrCat("params[", i, "] (", info->param_names[i], ") is not finite"));
      }
    }
    camera.prior_focal_length = RequireInteger(s, 5, "prior_focal_length", row) != 0;
    cameras.push_back(std::move(camera));
  }
  return cameras;
}

std::vector<DatabaseImage> ReadImages(sqlite3* db, const std::vector<DatabaseCamera>& cameras) {
  std::unordered_set<int64_t> camera_ids;
  for (const auto& c : cameras) camera_ids.insert(c.camera_id);
  Statement s(db, "SELECT image_id, name, camera_id FROM images ORDER BY image_id",
              "table 'images'");
  std::vector<DatabaseImage> images;
  std::unordered_set<int64_t> ids;
  std::unordered_set<std::string> names;
  int64_t index = 0;
  while (s.Step()) {
    Row row{"images"};
    row.index = index++;
    DatabaseImage image;
    image.image_id = RequireInteger(s, 0, "image_id", row);
    row.SetId("image_id", image.image_id);
    if (image.image_id < 0 || image.image_id >= kDatabaseMaxNumImages) {
      row.Fail(StrCat("image_id out of range [0, ", kDatabaseMaxNumImages, ")"));
    }
    if (!ids.insert(image.image_id).second) row.Fail("duplicate image_id");
    if (s.Type(1) != SQLITE_TEXT) {
      row.Fail(StrCat("column name is ", TypeName(s.Type(1)), ", expected TEXT"));
    }
    image.name = s.Text(1);
    if (image.name.empty()) row.Fail("empty name");
    if (!names.insert(image.name).second) row.Fail(StrCat("duplicate name '", image.name, "'"));
    image.camera_id = RequireInteger(s, 2, "camera_id", row);
    if (!camera_ids.count(image.camera_id)) {
      row.Fail(StrCat("camera_id ", image.camera_id, " is not in table 'cameras'"));
    }
    images.push_back(std::move(image));
  }
  return images;
}

// Keypoints: validates every row; calls on_row(image_id, rows, cols, blob)
// with blob = nullptr when with_data is false.
void ScanKeypoints(sqlite3* db, const std::unordered_set<int64_t>& image_ids, bool with_data,
                   const std::function<void(int64_t, int64_t, int64_t, const void*)>& on_row) {
  const std::string sql =
      with_data ? "SELECT image_id, rows, cols, data FROM keypoints ORDER BY image_id"
                : "SELECT image_id, rows, cols, length(data), typeof(data) FROM keypoints "
                  "ORDER BY image_id";
  Statement s(db, sql, "table 'keypoints'");
  std::unordered_set<int64_t> seen;
  int64_t index = 0;
  while (s.Step()) {
    Row row{"keypoints"};
    row.index = index++;
    const int64_t image_id = RequireInteger(s, 0, "image_id", row);
    row.SetId("image_id", image_id);
    if (!seen.insert(image_id).second) row.Fail("duplicate image_id");
    if (!image_ids.count(image_id)) {
      row.Fail(StrCat("image_id ", image_id, " is not in table 'images'"));
    }
    const int64_t rows = RequireInteger(s, 1, "rows", row);
    const int64_t cols = RequireInteger(s, 2, "cols", row);
    if (rows < 0 || cols < 0) row.Fail(StrCat("negative size ", rows, " x ", cols));
    if (rows > 0 ? (cols != 2 && cols != 4 && cols != 6)
                 : (cols != 0 && cols != 2 && cols != 4 && cols != 6)) {
      row.Fail(StrCat("cols = ", cols, ", expected 2, 4 or 6"));
    }
    int64_t bytes;
    if (with_data) {
      bytes = BlobBytes(s, 3, "data", row);
    } else {
      const std::string type = s.Text(4);
      if (type != "blob" && type != "null") {
        row.Fail(StrCat("column data is ", type, ", expected BLOB"));
      }
      bytes = type == "null" ? 0 : s.Int64(3);
    }
    if (!BlobSizeMatches(rows, cols, 4, bytes)) {
      row.Fail(BlobSizeProblem("data", rows, cols, 4, bytes));
    }
    const void* blob = nullptr;
    if (with_data && rows > 0) {
      blob = s.Blob(3);
      const unsigned char* p = static_cast<const unsigned char*>(blob);
      for (int64_t r = 0; r < rows; ++r) {
        float xy[2];
        std::memcpy(xy, p + (r * cols) * 4, 8);
        if (!std::isfinite(xy[0]) || !std::isfinite(xy[1])) {
          row.Fail(StrCat("keypoint ", r, " has non-finite coordinates"));
        }
      }
    }
    on_row(image_id, rows, cols, blob);
  }
}

struct PairRow {
  int64_t pair_id;
  int64_t image_id1;
  int64_t image_id2;
  int64_t rows;
  const void* data;  // rows x 2 uint32, possibly unaligned; nullptr if rows == 0
  int config;
  std::optional<Eigen::Matrix3d> F, E, H;
};

std::optional<Eigen::Matrix3d> ReadMatrix3(const Statement& s, int col, const char* column,
                                           const Row& row) {
  const int64_t bytes = BlobBytes(s, col, column, row);
  if (bytes == 0) return std::nullopt;
  if (bytes != 72) {
    row.Fail(StrCat(column, " blob has ", bytes, " bytes, expected 72 (3x3 doubles)"));
  }
  double v[9];
  std::memcpy(v, s.Blob(col), 72);
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      m(r, c) = v[3 * r + c];  // row-major
    }
  }
  if (!m.allFinite()) row.Fail(StrCat(column, " is not finite"));
  return m;
}

// matches or two_view_geometries: validates every row, including every match
// index against the images' keypoint counts.
void ScanPairs(sqlite3* db, const Schema& schema, bool two_view,
               const std::unordered_map<int64_t, int64_t>& num_keypoints,
               const std::function<void(const PairRow&)>& on_row) {
  const char* table = two_view ? "two_view_geometries" : "matches";
  const std::string sql =
      two_view ? "SELECT pair_id, rows, cols, data, config, F, E, H FROM two_view_geometries "
                 "ORDER BY pair_id"
               : "SELECT pair_id, rows, cols, data FROM matches ORDER BY pair_id";
  Statement s(db, sql, StrCat("table '", table, "'"));
  const int max_config = schema.version == DatabaseSchemaVersion::kColmap4
                             ? kNumTwoViewGeometryConfigs - 1
                             : static_cast<int>(TwoViewGeometryConfig::kMultiple);
  int64_t index = 0;
  int64_t previous = -1;
  PairRow pr;
  while (s.Step()) {
    Row row{table};
    row.index = index++;
    pr.pair_id = RequireInteger(s, 0, "pair_id", row);
    row.SetId("pair_id", pr.pair_id);
    if (pr.pair_id == previous) row.Fail("duplicate pair_id");
    previous = pr.pair_id;
    if (pr.pair_id < 0) row.Fail("negative pair_id");
    PairIdToImagePair(pr.pair_id, &pr.image_id1, &pr.image_id2);
    row.is_pair = true;
    row.image_id1 = pr.image_id1;
    row.image_id2 = pr.image_id2;
    if (pr.image_id1 == pr.image_id2) row.Fail("self pair (both images are the same)");
    if (pr.image_id1 > pr.image_id2) {
      row.Fail("pair_id does not encode (smaller id, larger id) as COLMAP does");
    }
    const auto it1 = num_keypoints.find(pr.image_id1);
    const auto it2 = num_keypoints.find(pr.image_id2);
    if (it1 == num_keypoints.end()) {
      row.Fail(StrCat("image_id ", pr.image_id1, " is not in table 'images'"));
    }
    if (it2 == num_keypoints.end()) {
      row.Fail(StrCat("image_id ", pr.image_id2, " is not in table 'images'"));
    }
    pr.rows = RequireInteger(s, 1, "rows", row);
    const int64_t cols = RequireInteger(s, 2, "cols", row);
    if (pr.rows < 0 || cols < 0) row.Fail(StrCat("negative size ", pr.rows, " x ", cols));
    if (pr.rows > 0 ? cols != 2 : (cols != 0 && cols != 2)) {
      row.Fail(StrCat("cols = ", cols, ", expected 2"));
    }
    const int64_t bytes = BlobBytes(s, 3, "data", row);
    if (!BlobSizeMatches(pr.rows, cols, 4, bytes)) {
      row.Fail(BlobSizeProblem("data", pr.rows, cols, 4, bytes));
    }
    pr.data = pr.rows > 0 ? s.Blob(3) : nullptr;
    const unsigned char* p = static_cast<const unsigned char*>(pr.data);
    const int64_t n1 = it1->second, n2 = it2->second;
    for (int64_t r = 0; r < pr.rows; ++r) {
      uint32_t idx[2];
      std::memcpy(idx, p + 8 * r, 8);
      if (idx[0] >= n1 || idx[1] >= n2) {
        const bool first = idx[0] >= n1;
        row.Fail(StrCat("match ", r, ": keypoint index ", first ? idx[0] : idx[1],
                        " >= the ", first ? n1 : n2, " keypoints of image ",
                        first ? pr.image_id1 : pr.image_id2));
      }
    }
    if (two_view) {
      const int64_t config = RequireInteger(s, 4, "config", row);
      if (config < 0 || config > max_config) {
        row.Fail(StrCat("unknown two-view geometry config ", config, " (known: 0-", max_config,
                        ")"));
      }
      pr.config = static_cast<int>(config);
      pr.F = ReadMatrix3(s, 5, "F", row);
      pr.E = ReadMatrix3(s, 6, "E", row);
      pr.H = ReadMatrix3(s, 7, "H", row);
    } else {
      pr.config = 0;
    }
    on_row(pr);
  }
}

DatabaseMatchIndices CopyMatches(const PairRow& pr) {
  DatabaseMatchIndices m(pr.rows, 2);
  if (pr.rows > 0) std::memcpy(m.data(), pr.data, 8 * pr.rows);
  return m;
}

// Everything the readers need, from one open connection.
struct ReadState {
  Schema schema;
  std::vector<DatabaseCamera> cameras;
  std::vector<DatabaseImage> images;
  std::unordered_map<int64_t, int64_t> num_keypoints;  // every image, 0 if no row
};

ReadState ReadHeaderTables(sqlite3* db, bool check_integrity) {
  ReadState state;
  // Reading the schema is the first access to the file: SQLite reports a
  // bad file here.
  state.schema = ReadSchema(db);
  if (check_integrity) QuickCheck(db);
  state.cameras = ReadCameras(db, state.schema);
  state.images = ReadImages(db, state.cameras);
  for (const auto& image : state.images) state.num_keypoints[image.image_id] = 0;
  return state;
}

std::unordered_set<int64_t> ImageIds(const ReadState& state) {
  std::unordered_set<int64_t> ids;
  for (const auto& image : state.images) ids.insert(image.image_id);
  return ids;
}

DatabaseSummary Summarise(sqlite3* db, bool check_integrity, const std::string& path) {
  ReadState state = ReadHeaderTables(db, check_integrity);
  DatabaseSummary summary;
  summary.path = path;
  summary.schema_version = state.schema.version;
  summary.user_version = state.schema.user_version;
  summary.cameras = state.cameras;
  summary.num_images = static_cast<int64_t>(state.images.size());
  for (const auto& c : state.cameras) summary.num_images_per_camera[c.camera_id] = 0;
  for (const auto& image : state.images) ++summary.num_images_per_camera[image.camera_id];

  ScanKeypoints(db, ImageIds(state), /*with_data=*/true,
                [&](int64_t image_id, int64_t rows, int64_t, const void*) {
                  state.num_keypoints[image_id] = rows;
                  ++summary.num_images_with_keypoints;
                  summary.num_keypoints += rows;
                });
  std::vector<int64_t> counts;
  counts.reserve(state.images.size());
  for (const auto& image : state.images) counts.push_back(state.num_keypoints[image.image_id]);
  std::sort(counts.begin(), counts.end());
  if (!counts.empty()) {
    summary.min_keypoints = counts.front();
    summary.max_keypoints = counts.back();
    const size_t n = counts.size();
    summary.median_keypoints =
        n % 2 == 1 ? double(counts[n / 2]) : 0.5 * (double(counts[n / 2 - 1]) + counts[n / 2]);
  }
  if (state.schema.tables.count("descriptors")) {
    Statement s(db, "SELECT COUNT(*) FROM descriptors", "table 'descriptors'");
    if (s.Step()) summary.num_descriptor_rows = s.Int64(0);
  }

  ScanPairs(db, state.schema, /*two_view=*/false, state.num_keypoints, [&](const PairRow& pr) {
    ++summary.num_matched_pairs;
    summary.num_matches += pr.rows;
  });

  // Union-find over the images for the view graph.
  std::unordered_map<int64_t, size_t> index_of;
  for (size_t i = 0; i < state.images.size(); ++i) index_of[state.images[i].image_id] = i;
  std::vector<size_t> parent(state.images.size());
  std::iota(parent.begin(), parent.end(), size_t(0));
  const std::function<size_t(size_t)> find = [&](size_t i) {
    while (parent[i] != i) {
      parent[i] = parent[parent[i]];
      i = parent[i];
    }
    return i;
  };
  ScanPairs(db, state.schema, /*two_view=*/true, state.num_keypoints, [&](const PairRow& pr) {
    ++summary.num_two_view_geometries;
    ++summary.pairs_per_config[pr.config];
    if (pr.rows > 0) {
      ++summary.num_pairs_with_inliers;
      ++summary.pairs_with_inliers_per_config[pr.config];
      summary.num_inlier_matches += pr.rows;
      const size_t a = find(index_of.at(pr.image_id1)), b = find(index_of.at(pr.image_id2));
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  });
  std::map<size_t, std::vector<int64_t>> components;
  for (size_t i = 0; i < state.images.size(); ++i) {
    components[find(i)].push_back(state.images[i].image_id);
  }
  for (auto& [root, ids] : components) summary.connected_components.push_back(std::move(ids));
  std::stable_sort(summary.connected_components.begin(), summary.connected_components.end(),
                   [](const auto& a, const auto& b) { return a.size() > b.size(); });

  if (state.images.empty()) summary.warnings.push_back("the database has no images");
  if (state.cameras.size() > 1) {
    const bool identical = AllSameModelSizeAndParams(state.cameras);
    summary.warnings.push_back(
        StrCat("the database has ", state.cameras.size(),
               " cameras; quarch self-calibrates one camera shared by all images (COLMAP "
               "makes one camera per image unless feature_extractor runs with "
               "--ImageReader.single_camera 1)",
               identical ? "; these are identical (model, size, parameters): they are "
                           "calibrated as one"
                         : "; these differ: choose one by its camera_id"));
  }
  for (const auto& [camera_id, n] : summary.num_images_per_camera) {
    if (n == 0) summary.warnings.push_back(StrCat("camera ", camera_id, " has no images"));
  }
  if (summary.connected_components.size() > 1) {
    summary.warnings.push_back(StrCat("the view graph has ", summary.connected_components.size(),
                                      " connected components"));
  }
  return summary;
}

}  // namespace

int64_t ImagePairToPairId(int64_t image_id1, int64_t image_id2) {
  if (image_id1 > image_id2) std::swap(image_id1, image_id2);
  return kDatabaseMaxNumImages * image_id1 + image_id2;
}

void PairIdToImagePair(int64_t pair_id, int64_t* image_id1, int64_t* image_id2) {
  *image_id2 = pair_id % kDatabaseMaxNumImages;
  *image_id1 = (pair_id - *image_id2) / kDatabaseMaxNumImages;
}

namespace {
const char* const kConfigNames[kNumTwoViewGeometryConfigs] = {
    "UNDEFINED", "DEGENERATE",          "CALIBRATED", "UNCALIBRATED", "PLANAR",
    "PANORAMIC", "PLANAR_OR_PANORAMIC", "WATERMARK",  "MULTIPLE",     "CALIBRATED_RIG"};
}  // namespace

std::string TwoViewGeometryConfigName(int config) {
  if (config < 0 || config >= kNumTwoViewGeometryConfigs) {
    throw InputError(StrCat("unknown two-view geometry config ", config));
  }
  return kConfigNames[config];
}

int TwoViewGeometryConfigFromName(const std::string& name) {
  for (int i = 0; i < kNumTwoViewGeometryConfigs; ++i) {
    if (name == kConfigNames[i]) return i;
  }
  throw InputError(StrCat("unknown two-view geometry config '", name, "'"));
}

std::string DatabaseSchemaVersionName(DatabaseSchemaVersion version) {
  return version == DatabaseSchemaVersion::kColmap4 ? "COLMAP 4.x" : "COLMAP 3.x";
}

const DatabaseCamera* DatabaseContents::FindCamera(int64_t camera_id) const {
  auto it = std::lower_bound(cameras.begin(), cameras.end(), camera_id,
                             [](const DatabaseCamera& c, int64_t id) { return c.camera_id < id; });
  return (it != cameras.end() && it->camera_id == camera_id) ? &*it : nullptr;
}

const DatabaseImage* DatabaseContents::FindImage(int64_t image_id) const {
  auto it = std::lower_bound(images.begin(), images.end(), image_id,
                             [](const DatabaseImage& c, int64_t id) { return c.image_id < id; });
  return (it != images.end() && it->image_id == image_id) ? &*it : nullptr;
}

int64_t DatabaseContents::NumKeypoints(int64_t image_id) const {
  auto it = keypoints.find(image_id);
  return it == keypoints.end() ? 0 : it->second.rows();
}

DatabaseContents ReadDatabase(const std::string& path, const DatabaseReadOptions& options) {
  Sqlite db(path, /*read_write=*/false);
  ReadState state = ReadHeaderTables(db.get(), options.check_integrity);
  DatabaseContents contents;
  contents.path = path;
  contents.schema_version = state.schema.version;
  contents.user_version = state.schema.user_version;
  contents.cameras = state.cameras;
  contents.images = state.images;
  ScanKeypoints(db.get(), ImageIds(state), options.read_keypoints,
                [&](int64_t image_id, int64_t rows, int64_t cols, const void* blob) {
                  state.num_keypoints[image_id] = rows;
                  if (!options.read_keypoints) return;
                  DatabaseKeypoints kp(rows, 2);
                  const unsigned char* p = static_cast<const unsigned char*>(blob);
                  if (cols == 2) {
                    if (rows > 0) std::memcpy(kp.data(), p, 8 * rows);
                  } else {
                    for (int64_t r = 0; r < rows; ++r) {
                      std::memcpy(kp.data() + 2 * r, p + 4 * cols * r, 8);
                    }
                  }
                  contents.keypoints.emplace(image_id, std::move(kp));
                });
  if (options.read_matches) {
    ScanPairs(db.get(), state.schema, false, state.num_keypoints, [&](const PairRow& pr) {
      DatabaseMatches m;
      m.pair_id = pr.pair_id;
      m.image_id1 = pr.image_id1;
      m.image_id2 = pr.image_id2;
      m.matches = CopyMatches(pr);
      contents.matches.push_back(std::move(m));
    });
  }
  if (options.read_two_view_geometries) {
    ScanPairs(db.get(), state.schema, true, state.num_keypoints, [&](const PairRow& pr) {
      DatabaseTwoViewGeometry g;
      g.pair_id = pr.pair_id;
      g.image_id1 = pr.image_id1;
      g.image_id2 = pr.image_id2;
      g.config = pr.config;
      g.inlier_matches = CopyMatches(pr);
      g.F = pr.F;
      g.E = pr.E;
      g.H = pr.H;
      contents.two_view_geometries.push_back(std::move(g));
    });
  }
  return contents;
}

DatabaseSummary ValidateDatabase(const std::string& path,
                                 const DatabaseValidateOptions& options) {
  Sqlite db(path, /*read_write=*/false);
  return Summarise(db.get(), options.check_integrity, path);
}

// ---------------------------------------------------------------------------
// Writing a new database.

const std::vector<std::string>& Colmap38SchemaStatements() {
  // Verbatim from sqlite_master of a database made by COLMAP 3.8's
  // `colmap database_creator`.
  static const std::vector<std::string> statements = {
      "CREATE TABLE cameras   (camera_id            INTEGER  PRIMARY KEY AUTOINCREMENT  NOT "
      "NULL,    model                INTEGER                             NOT NULL,    width    "
      "            INTEGER                             NOT NULL,    height               "
      "INTEGER                             NOT NULL,    params               BLOB,    "
      "prior_focal_length   INTEGER                             NOT NULL)",
      "CREATE TABLE images   (image_id   INTEGER  PRIMARY KEY AUTOINCREMENT  NOT NULL,    name  "
      "     TEXT                                NOT NULL UNIQUE,    camera_id  INTEGER         "
      "                    NOT NULL,    prior_qw   REAL,    prior_qx   REAL,    prior_qy   "
      "REAL,    prior_qz   REAL,    prior_tx   REAL,    prior_ty   REAL,    prior_tz   "
      "REAL,CONSTRAINT image_id_check CHECK(image_id >= 0 and image_id < "
      "2147483647),FOREIGN KEY(camera_id) REFERENCES cameras(camera_id))",
      "CREATE UNIQUE INDEX index_name ON images(name)",
      "CREATE TABLE keypoints   (image_id  INTEGER  PRIMARY KEY  NOT NULL,    rows      INTEGER "
      "              NOT NULL,    cols      INTEGER               NOT NULL,    data      "
      "BLOB,FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE)",
      "CREATE TABLE descriptors   (image_id  INTEGER  PRIMARY KEY  NOT NULL,    rows      "
      "INTEGER               NOT NULL,    cols      INTEGER               NOT NULL,    data    "
      "  BLOB,FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE)",
      "CREATE TABLE matches   (pair_id  INTEGER  PRIMARY KEY  NOT NULL,    rows     INTEGER    "
      "           NOT NULL,    cols     INTEGER               NOT NULL,    data     BLOB)",
      "CREATE TABLE two_view_geometries   (pair_id  INTEGER  PRIMARY KEY  NOT NULL,    rows    "
      " INTEGER               NOT NULL,    cols     INTEGER               NOT NULL,    data    "
      " BLOB,    config   INTEGER               NOT NULL,    F        BLOB,    E        BLOB, "
      "   H        BLOB,    qvec     BLOB,    tvec     BLOB)",
  };
  return statements;
}

void WriteNewDatabase(const std::string& path, const DatabaseNewContents& contents) {
  if (PathExists(path)) {
    throw InputError(StrCat("cannot create database ", path, ": the file exists"));
  }
  const std::string tmp = StrCat(path, ".tmp-", ::getpid());
  auto remove_tmp = [&]() {
    std::error_code ec;
    for (const char* suffix : {"", "-wal", "-shm", "-journal"}) fs::remove(tmp + suffix, ec);
  };
  remove_tmp();
  try {
    {
      SqliteNew db(tmp);
      db.Exec("PRAGMA journal_mode = WAL", "creating the database");
      db.Exec("PRAGMA synchronous = OFF", "creating the database");
      db.Exec("PRAGMA foreign_keys = ON", "creating the database");
      db.Exec("PRAGMA user_version = 3800", "creating the database");
      db.Exec("BEGIN TRANSACTION", "creating the database");
      for (const std::string& sql : Colmap38SchemaStatements()) {
        db.Exec(sql, "creating the database");
      }
      {
        Statement s(db.get(),
                    "INSERT INTO cameras(camera_id, model, width, height, params, "
                    "prior_focal_length) VALUES(?, ?, ?, ?, ?, ?)",
                    "writing table 'cameras'");
        for (const auto& c : contents.cameras) {
          s.BindInt64(1, c.camera_id);
          s.BindInt64(2, c.model_id);
          s.BindInt64(3, c.width);
          s.BindInt64(4, c.height);
          s.BindBlob(5, c.params.data(), c.params.size() * sizeof(double));
          s.BindInt64(6, c.prior_focal_length ? 1 : 0);
          s.Step();
          s.Reset();
        }
      }
      {
        Statement s(db.get(), "INSERT INTO images(image_id, name, camera_id) VALUES(?, ?, ?)",
                    "writing table 'images'");
        for (const auto& image : contents.images) {
          s.BindInt64(1, image.image_id);
          s.BindText(2, image.name);
          s.BindInt64(3, image.camera_id);
          s.Step();
          s.Reset();
        }
      }
      {
        Statement s(db.get(), "INSERT INTO keypoints(image_id, rows, cols, data) VALUES(?, ?, 2, ?)",
                    "writing table 'keypoints'");
        for (const auto& [image_id, kp] : contents.keypoints) {
          s.BindInt64(1, image_id);
          s.BindInt64(2, kp.rows());
          s.BindBlob(3, kp.data(), kp.size() * sizeof(float));
          s.Step();
          s.Reset();
        }
      }
      {
        Statement s(db.get(),
                    "INSERT INTO descriptors(image_id, rows, cols, data) VALUES(?, ?, 128, ?)",
                    "writing table 'descriptors'");
        for (const auto& [image_id, d] : contents.descriptors) {
          s.BindInt64(1, image_id);
          s.BindInt64(2, d.rows());
          s.BindBlob(3, d.data(), d.size());
          s.Step();
          s.Reset();
        }
      }
      {
        Statement s(db.get(), "INSERT INTO matches(pair_id, rows, cols, data) VALUES(?, ?, 2, ?)",
                    "writing table 'matches'");
        for (const auto& m : contents.matches) {
          s.BindInt64(1, m.pair_id);
          s.BindInt64(2, m.matches.rows());
          s.BindBlob(3, m.matches.data(), m.matches.size() * sizeof(uint32_t));
          s.Step();
          s.Reset();
        }
      }
      {
        Statement s(db.get(),
                    "INSERT INTO two_view_geometries(pair_id, rows, cols, data, config, F, E, H, "
                    "qvec, tvec) VALUES(?, ?, 2, ?, ?, ?, ?, ?, ?, ?)",
                    "writing table 'two_view_geometries'");
        const double zeros[4] = {0, 0, 0, 0};
        for (const auto& g : contents.two_view_geometries) {
          s.BindInt64(1, g.pair_id);
          s.BindInt64(2, g.inlier_matches.rows());
          s.BindBlob(3, g.inlier_matches.data(), g.inlier_matches.size() * sizeof(uint32_t));
          s.BindInt64(4, g.config);
          // Row-major 3x3 blobs; the arrays live until Step().
          double blobs[3][9];
          const std::optional<Eigen::Matrix3d>* ms[3] = {&g.F, &g.E, &g.H};
          for (int k = 0; k < 3; ++k) {
            if (ms[k]->has_value()) {
              for (int r = 0; r < 3; ++r) {
                for (int c = 0; c < 3; ++c) blobs[k][3 * r + c] = (**ms[k])(r, c);
              }
              s.BindBlob(5 + k, blobs[k], sizeof(blobs[k]));
            } else {
              s.BindNull(5 + k);
            }
          }
          s.BindBlob(8, zeros, 4 * sizeof(double));
          s.BindBlob(9, zeros, 3 * sizeof(double));
          s.Step();
          s.Reset();
        }
      }
      db.Exec("COMMIT", "creating the database");
      db.Close();
    }
    // Everything must read back as a valid database before it is put in
    // place.
    DatabaseValidateOptions validate;
    validate.check_integrity = true;
    ValidateDatabase(tmp, validate);
    std::string error;
    if (!LinkExclusive(tmp, path, &error)) {
      throw InputError(StrCat("cannot create database ", path, ": ", error));
    }
    remove_tmp();
  } catch (...) {
    remove_tmp();
    throw;
  }
}

// ---------------------------------------------------------------------------
// Writing a camera back.

std::string ChooseDatabaseBackupPath(const std::string& path, bool* already_identical) {
  *already_identical = false;
  for (int i = 0; i < 10000; ++i) {
    const std::string candidate = i == 0 ? path + ".bak" : StrCat(path, ".bak.", i);
    if (!PathExists(candidate)) return candidate;
    if (FilesIdentical(path, candidate)) {
      *already_identical = true;
      return candidate;
    }
  }
  throw InputError(StrCat("cannot choose a backup path for ", path,
                          ": .bak to .bak.9999 all exist"));
}

namespace {

// Copies src to dst (which must not exist) through a temporary file, fsyncs
// it and checks that it is byte-identical.
void CopyFileExclusive(const std::string& src, const std::string& dst) {
  const std::string tmp = StrCat(dst, ".tmp-", ::getpid());
  std::error_code ec;
  fs::remove(tmp, ec);
  auto fail = [&](const std::string& why) {
    fs::remove(tmp, ec);
    throw InputError(StrCat("cannot back up ", src, " to ", dst, ": ", why));
  };
  if (!fs::copy_file(src, tmp, ec) || ec) fail(ec ? ec.message() : "copy failed");
  const int fd = ::open(tmp.c_str(), O_RDONLY);
  if (fd < 0 || ::fsync(fd) != 0) {
    if (fd >= 0) ::close(fd);
    fail(std::strerror(errno));
  }
  ::close(fd);
  if (!FilesIdentical(src, tmp)) fail("the copy differs from the original");
  std::string error;
  if (!LinkExclusive(tmp, dst, &error)) fail(error);
}

std::vector<unsigned char> ParamsBytes(const std::vector<double>& params) {
  std::vector<unsigned char> bytes(params.size() * sizeof(double));
  if (!bytes.empty()) std::memcpy(bytes.data(), params.data(), bytes.size());
  return bytes;
}

}  // namespace

DatabaseWriteCameraResult WriteCameraToDatabase(const std::string& path, int64_t camera_id,
                                                int model_id, const std::vector<double>& params,
                                                bool prior_focal_length,
                                                const DatabaseWriteCameraOptions& options) {
  return WriteCamerasToDatabase(path, {camera_id}, model_id, params, prior_focal_length, options);
}

DatabaseWriteCameraResult WriteCamerasToDatabase(const std::string& path,
                                                 const std::vector<int64_t>& camera_ids,
                                                 int model_id, const std::vector<double>& params,
                                                 bool prior_focal_length,
                                                 const DatabaseWriteCameraOptions& options) {
  THROW_CHECK(options.Check());
  THROW_CHECK(!camera_ids.empty());
  THROW_CHECK(std::set<int64_t>(camera_ids.begin(), camera_ids.end()).size() == camera_ids.size())
      << "camera ids written twice";
  CheckSqliteFile(path);
  if (FileSizeOrMinusOne(path + "-wal") > 0) {
    throw InputError(StrCat("refusing to write ", path, ": ", path,
                            "-wal holds uncheckpointed changes (is another program using the "
                            "database? close it first)"));
  }
  if (PathExists(path + "-journal")) {
    throw InputError(StrCat("refusing to write ", path, ": ", path,
                            "-journal exists (an interrupted or running transaction)"));
  }
  // 1. Validate everything, read-only.
  DatabaseValidateOptions validate;
  validate.check_integrity = options.check_integrity;
  const DatabaseSummary summary = ValidateDatabase(path, validate);
  DatabaseWriteCameraResult result;
  for (const int64_t camera_id : camera_ids) {
    const DatabaseCamera* old = nullptr;
    for (const auto& c : summary.cameras) {
      if (c.camera_id == camera_id) old = &c;
    }
    if (!old) {
      throw InputError(StrCat("camera_id ", camera_id, " is not in table 'cameras' of ", path));
    }
    result.old_cameras.push_back(*old);
  }
  result.old_camera = result.old_cameras[0];
  const CameraModelInfo& model = GetCameraModel(model_id);
  if (summary.schema_version == DatabaseSchemaVersion::kColmap3 && !model.in_colmap_3_8) {
    throw InputError(StrCat("camera model ", model.name,
                            " is COLMAP 4.x only; this is a COLMAP 3.x database"));
  }
  if (static_cast<int>(params.size()) != model.num_params) {
    throw InputError(StrCat("camera model ", model.name, " has ", model.num_params,
                            " params (", CameraModelParamsInfo(model_id), "), got ",
                            params.size()));
  }
  for (size_t i = 0; i < params.size(); ++i) {
    if (!std::isfinite(params[i])) {
      throw InputError(StrCat("param ", i, " (", model.param_names[i], ") is not finite"));
    }
  }
  for (const DatabaseCamera& old : result.old_cameras) {
    DatabaseCamera c = old;
    c.model_id = model_id;
    c.params = params;
    c.prior_focal_length = prior_focal_length;
    result.new_cameras.push_back(c);
  }
  result.new_camera = result.new_cameras[0];

  // 2. Back up.
  bool created_backup = false;
  if (options.backup) {
    bool identical = false;
    result.backup_path = ChooseDatabaseBackupPath(path, &identical);
    if (!identical) {
      CopyFileExclusive(path, result.backup_path);
      created_backup = true;
    }
  }

  // 3. One transaction.
  try {
    Sqlite db(path, /*read_write=*/true);
    db.Exec("BEGIN IMMEDIATE", "writing table 'cameras'");
    try {
      // The database could have changed between validation and the lock.
      const Schema schema = ReadSchema(db.get());
      const std::vector<DatabaseCamera> cameras = ReadCameras(db.get(), schema);
      const std::vector<unsigned char> bytes = ParamsBytes(params);
      for (size_t w = 0; w < camera_ids.size(); ++w) {
        const int64_t camera_id = camera_ids[w];
        const DatabaseCamera& old_camera = result.old_cameras[w];
        bool found = false;
        for (const auto& c : cameras) {
          if (c.camera_id != camera_id) continue;
          found = c.model_id == old_camera.model_id && c.params == old_camera.params &&
                  c.width == old_camera.width && c.height == old_camera.height;
        }
        if (!found) {
          throw InputError(StrCat("camera ", camera_id, " changed while validating ", path));
        }
        {
          Statement s(db.get(),
                      "UPDATE cameras SET model = ?, params = ?, prior_focal_length = ? "
                      "WHERE camera_id = ?",
                      StrCat("table 'cameras', row camera_id=", camera_id));
          s.BindInt64(1, model_id);
          s.BindBlob(2, bytes.data(), bytes.size());
          s.BindInt64(3, prior_focal_length ? 1 : 0);
          s.BindInt64(4, camera_id);
          s.Step();
          if (s.Changes() != 1) {
            throw InputError(StrCat("table 'cameras', row camera_id=", camera_id,
                                    ": the update changed ", s.Changes(), " rows, expected 1"));
          }
        }
        {
          Statement s(db.get(),
                      "SELECT model, params, prior_focal_length FROM cameras WHERE camera_id = ?",
                      StrCat("table 'cameras', row camera_id=", camera_id));
          s.BindInt64(1, camera_id);
          if (!s.Step() || s.Type(1) != SQLITE_BLOB || s.Int64(0) != model_id ||
              s.Bytes(1) != static_cast<int>(bytes.size()) ||
              std::memcmp(s.Blob(1), bytes.data(), bytes.size()) != 0 ||
              s.Int64(2) != (prior_focal_length ? 1 : 0)) {
            throw InputError(StrCat("table 'cameras', row camera_id=", camera_id,
                                    ": the row does not read back as written"));
          }
        }
      }
      db.Exec("COMMIT", "writing table 'cameras'");
    } catch (...) {
      char* err = nullptr;
      sqlite3_exec(db.get(), "ROLLBACK", nullptr, nullptr, &err);
      sqlite3_free(err);
      throw;
    }
  } catch (...) {
    if (created_backup) {
      std::error_code ec;
      fs::remove(result.backup_path, ec);
    }
    throw;
  }
  return result;
}

}  // namespace quarch
