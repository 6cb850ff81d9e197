#include "Vocabulary.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <numeric>
#include <random>
#include <stdexcept>
#include <thread>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

namespace sfgslam {

namespace {

// DBoW2 bounds on the header (TemplatedVocabulary::loadFromTextFile accepts k <= 20 and
// L <= 10; we allow the same).
constexpr int kMaxBranching = 20;
constexpr int kMaxLevels = 10;

// Binary format: magic, version, then the header fields and the per-node arrays,
// little-endian as written by x86 / ARM.
constexpr char kBinaryMagic[8] = {'S', 'F', 'G', 'V', 'O', 'C', 'B', '\n'};
constexpr uint32_t kBinaryVersion = 1;

// Text parsing is split into chunks of at least this size, one thread each (at most one
// per core): below it the thread start costs more than the parsing.
constexpr std::size_t kMinChunkBytes = 1 << 20;

// k-medians stops when no descriptor changes cluster, or after this many rounds
// (DBoW2 runs to convergence; the cap only guards against oscillation).
constexpr int kMaxKMediansRounds = 100;

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

File Open(const std::string& path, const char* mode) {
  File f(std::fopen(path.c_str(), mode));
  if (!f) {
    throw std::runtime_error(path + ": cannot open (" + std::strerror(errno) + ")");
  }
  return f;
}

// A read-only view of a whole file. mmap with MAP_POPULATE maps the page cache directly:
// no zero-filled buffer and no copy of ~150 MB, which is a fifth of a text load.
class MappedFile {
 public:
  explicit MappedFile(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY);
    if (fd < 0) throw std::runtime_error(path + ": cannot open (" + std::strerror(errno) + ")");
    struct stat st {};
    if (::fstat(fd, &st) != 0) {
      ::close(fd);
      throw std::runtime_error(path + ": cannot determine the file size");
    }
    size_ = static_cast<std::size_t>(st.st_size);
    if (size_ > 0) {
      void* m = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
      if (m == MAP_FAILED) {
        ::close(fd);
        throw std::runtime_error(path + ": cannot map (" + std::strerror(errno) + ")");
      }
      data_ = static_cast<const char*>(m);
    }
    ::close(fd);
  }
  ~MappedFile() {
    if (data_) ::munmap(const_cast<char*>(data_), size_);
  }
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  const char* data() const { return data_; }
  std::size_t size() const { return size_; }

 private:
  const char* data_ = nullptr;
  std::size_t size_ = 0;
};

// Closes a file written next to `path` and renames it over `path`: a vocabulary mapped
// from the old file (a binary load) keeps its inode, so `convert v.bin v.bin` cannot pull
// the pages out from under itself, and a failed write leaves the old file intact.
void Commit(File f, bool ok, const std::string& partial, const std::string& path) {
  ok = std::fclose(f.release()) == 0 && ok;
  if (!ok || std::rename(partial.c_str(), path.c_str()) != 0) {
    std::remove(partial.c_str());
    throw std::runtime_error(path + ": write error");
  }
}

unsigned Workers(std::size_t bytes) {
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  return static_cast<unsigned>(std::clamp<std::size_t>(bytes / kMinChunkBytes, 1, cores));
}

// Runs fn(0) .. fn(n - 1) on n threads (the calling thread takes the last one).
template <typename Fn>
void Parallel(unsigned n, Fn fn) {
  std::vector<std::thread> threads;
  for (unsigned i = 0; i + 1 < n; ++i) threads.emplace_back(fn, i);
  fn(n - 1);
  for (auto& t : threads) t.join();
}

// Without -mpopcnt (the default build is portable), __builtin_popcountll is a call into
// libgcc; the inline SWAR count is faster than that call and exact.
inline int PopCount(uint64_t x) {
#if defined(__POPCNT__)
  return __builtin_popcountll(x);
#else
  x = x - ((x >> 1) & 0x5555555555555555ull);
  x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
  x = (x + (x >> 4)) & 0x0f0f0f0f0f0f0f0full;
  return static_cast<int>((x * 0x0101010101010101ull) >> 56);
#endif
}

inline int Hamming(const uint8_t* a, const uint8_t* b) {
  int d = 0;
  for (int i = 0; i < ORBVocabulary::kDescriptorBytes; i += 8) {
    uint64_t x, y;
    std::memcpy(&x, a + i, 8);
    std::memcpy(&y, b + i, 8);
    d += PopCount(x ^ y);
  }
  return d;
}

// --- text parsing ---------------------------------------------------------------------

struct ParseError {
  std::size_t line = 0;  // 0: none
  std::string message;
};

inline bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r'; }

// A cursor over one line; each Read* skips leading blanks and fails without a number.
struct LineCursor {
  const char* p;
  const char* end;

  void SkipBlanks() {
    while (p < end && IsBlank(*p)) ++p;
  }
  bool ReadUnsigned(uint64_t max, uint64_t& out) {
    SkipBlanks();
    const char* start = p;
    uint64_t v = 0;
    while (p < end && *p >= '0' && *p <= '9') {
      v = v * 10 + static_cast<uint64_t>(*p - '0');
      if (v > max) return false;
      ++p;
    }
    out = v;
    return p != start && (p == end || IsBlank(*p));
  }
  // A descriptor byte: 1-3 digits, at most 255 (the bulk of a text vocabulary, hence
  // unrolled rather than the general loop above).
  bool ReadByte(uint8_t& out) {
    SkipBlanks();
    if (p == end) return false;
    unsigned v = static_cast<unsigned>(*p - '0');
    if (v > 9) return false;
    ++p;
    for (int i = 0; i < 2 && p < end; ++i) {
      const unsigned d = static_cast<unsigned>(*p - '0');
      if (d > 9) break;
      v = v * 10 + d;
      ++p;
    }
    out = static_cast<uint8_t>(v);
    return v <= 255 && (p == end || IsBlank(*p));
  }
  bool ReadDouble(double& out) {
    SkipBlanks();
    const auto [next, ec] = std::from_chars(p, end, out);
    if (ec != std::errc() || (next != end && !IsBlank(*next))) return false;
    p = next;
    return std::isfinite(out);
  }
  bool AtEnd() {
    SkipBlanks();
    return p == end;
  }
};

}  // namespace

// --- loading --------------------------------------------------------------------------

ORBVocabulary ORBVocabulary::Load(const std::string& path) {
  File f = Open(path, "rb");
  char magic[sizeof(kBinaryMagic)] = {};
  const std::size_t n = std::fread(magic, 1, sizeof(magic), f.get());
  f.reset();
  if (n == sizeof(magic) && std::memcmp(magic, kBinaryMagic, sizeof(magic)) == 0) {
    return LoadBinary(path);
  }
  return LoadText(path);
}

ORBVocabulary ORBVocabulary::LoadText(const std::string& path) {
  const MappedFile data(path);
  if (data.size() == 0) throw std::runtime_error(path + ":1: empty file");
  const char* const begin = data.data();
  const char* end = begin + data.size();
  while (end > begin && (IsBlank(end[-1]) || end[-1] == '\n')) --end;  // trailing blank lines

  // Header: `k L scoring weighting`.
  const char* headerEnd = static_cast<const char*>(std::memchr(begin, '\n', end - begin));
  if (!headerEnd) headerEnd = end;
  ORBVocabulary voc;
  {
    LineCursor c{begin, headerEnd};
    uint64_t k = 0, L = 0, scoring = 0, weighting = 0;
    if (!c.ReadUnsigned(kMaxBranching, k) || !c.ReadUnsigned(kMaxLevels, L) ||
        !c.ReadUnsigned(UINT32_MAX, scoring) || !c.ReadUnsigned(UINT32_MAX, weighting) ||
        !c.AtEnd() || k < 2 || L < 1) {
      throw std::runtime_error(path + ":1: expected the header `k L scoring weighting` with 2 <= k <= " +
                               std::to_string(kMaxBranching) + " and 1 <= L <= " +
                               std::to_string(kMaxLevels));
    }
    if (scoring != kScoringL1 || weighting != kWeightingTfIdf) {
      throw std::runtime_error(path + ":1: scoring " + std::to_string(scoring) + " / weighting " +
                               std::to_string(weighting) +
                               " not supported (only 0 0: L1 scoring, TF-IDF, as ORBvoc.txt)");
    }
    voc.k_ = static_cast<int>(k);
    voc.L_ = static_cast<int>(L);
    voc.scoring_ = static_cast<int>(scoring);
    voc.weighting_ = static_cast<int>(weighting);
  }
  const char* body = headerEnd < end ? headerEnd + 1 : end;

  // Chunks on line boundaries; pass 1 counts their lines so that pass 2 knows the node
  // id (and file line) each chunk starts at.
  const unsigned workers = Workers(static_cast<std::size_t>(end - body));
  std::vector<const char*> cuts(workers + 1, end);
  cuts[0] = body;
  for (unsigned i = 1; i < workers; ++i) {
    const char* guess = body + (end - body) * static_cast<std::ptrdiff_t>(i) / workers;
    guess = std::max(guess, cuts[i - 1]);
    const char* nl = static_cast<const char*>(std::memchr(guess, '\n', end - guess));
    cuts[i] = nl ? nl + 1 : end;
  }
  std::vector<std::size_t> lines(workers, 0);
  Parallel(workers, [&](unsigned w) {
    std::size_t n = 0;
    for (const char* p = cuts[w]; p < cuts[w + 1]; ++n) {
      const char* nl = static_cast<const char*>(std::memchr(p, '\n', cuts[w + 1] - p));
      p = nl ? nl + 1 : cuts[w + 1];
    }
    lines[w] = n;
  });
  std::vector<std::size_t> firstNode(workers, 1);
  for (unsigned w = 1; w < workers; ++w) firstNode[w] = firstNode[w - 1] + lines[w - 1];
  const std::size_t nodes = 1 + std::accumulate(lines.begin(), lines.end(), std::size_t{0});
  if (nodes > UINT32_MAX) throw std::runtime_error(path + ": too many nodes");
  if (nodes == 1) throw std::runtime_error(path + ": no nodes after the header");

  // Left uninitialised (NodeArray): the parsing threads write every node but the root.
  Arrays& a = voc.owned_;
  a.parent.resize(nodes);
  a.isLeaf.resize(nodes);
  a.descriptors.resize(nodes * kDescriptorBytes);
  a.weight.resize(nodes);
  a.parent[0] = 0;
  a.isLeaf[0] = 0;
  std::memset(a.descriptors.data(), 0, kDescriptorBytes);
  a.weight[0] = 0;

  std::vector<ParseError> errors(workers);
  Parallel(workers, [&](unsigned w) {
    std::size_t nid = firstNode[w];
    for (const char* p = cuts[w]; p < cuts[w + 1]; ++nid) {
      const char* nl = static_cast<const char*>(std::memchr(p, '\n', cuts[w + 1] - p));
      const char* lineEnd = nl ? nl : cuts[w + 1];
      LineCursor c{p, lineEnd};
      p = nl ? nl + 1 : cuts[w + 1];
      auto fail = [&](std::string message) {
        errors[w] = ParseError{nid + 1, std::move(message)};  // file line = node id + 1
      };
      uint64_t parent = 0, leaf = 0;
      if (!c.ReadUnsigned(UINT32_MAX, parent)) {
        fail("expected `parent is_leaf d0 .. d31 weight`: parent id missing or too large");
        return;
      }
      if (parent >= nid) {
        fail("parent " + std::to_string(parent) + " does not precede node " + std::to_string(nid));
        return;
      }
      if (!c.ReadUnsigned(1, leaf)) {
        fail("is_leaf must be 0 or 1");
        return;
      }
      uint8_t* d = &a.descriptors[nid * kDescriptorBytes];
      for (int b = 0; b < kDescriptorBytes; ++b) {
        if (!c.ReadByte(d[b])) {
          fail("descriptor byte " + std::to_string(b) + " missing or not in 0..255");
          return;
        }
      }
      double weight = 0;
      if (!c.ReadDouble(weight)) {
        fail("weight missing or not a finite number");
        return;
      }
      if (!c.AtEnd()) {
        fail("unexpected text after the weight");
        return;
      }
      a.parent[nid] = static_cast<NodeId>(parent);
      a.isLeaf[nid] = static_cast<uint8_t>(leaf);
      a.weight[nid] = weight;
    }
  });
  for (const ParseError& e : errors) {  // chunks are in file order: the first is the earliest
    if (e.line != 0) throw std::runtime_error(path + ":" + std::to_string(e.line) + ": " + e.message);
  }
  voc.Index(path);
  return voc;
}

namespace {

// Binary layout: a 64-byte header, then the arrays, 8-byte ones first so that every
// array is aligned in the (page-aligned) mapping:
//   weight f64[N] | parent u32[N] | childStart u32[N+1] | childList u32[N-1] |
//   wordOfNode u32[N] | words u32[W] | descriptors u8[32 N] | isLeaf u8[N]
struct BinaryHeader {
  char magic[8];
  uint32_t version, k, L, scoring, weighting, reserved;
  uint64_t nodes, words;
  char pad[16];
};
static_assert(sizeof(BinaryHeader) == 64, "the header is 64 bytes on disk");

struct BinaryLayout {
  std::size_t weight, parent, childStart, childList, wordOfNode, words, descriptors, isLeaf, end;
  BinaryLayout(std::size_t n, std::size_t w) {
    weight = sizeof(BinaryHeader);
    parent = weight + 8 * n;
    childStart = parent + 4 * n;
    childList = childStart + 4 * (n + 1);
    wordOfNode = childList + 4 * (n - 1);
    words = wordOfNode + 4 * n;
    descriptors = words + 4 * w;
    isLeaf = descriptors + ORBVocabulary::kDescriptorBytes * n;
    end = isLeaf + n;
  }
};

}  // namespace

ORBVocabulary ORBVocabulary::LoadBinary(const std::string& path) {
  auto file = std::make_shared<MappedFile>(path);
  const char* data = file->data();
  const std::size_t size = file->size();
  return FromBinary(std::move(file), data, size, path);
}

ORBVocabulary ORBVocabulary::LoadBinary(const uint8_t* bytes, std::size_t size, const std::string& name) {
  // A copy in 8-byte words: the f64 array must be aligned, which a caller's slice need not be.
  auto copy = std::make_shared<std::vector<uint64_t>>((size + 7) / 8);
  if (size > 0) std::memcpy(copy->data(), bytes, size);
  const char* data = reinterpret_cast<const char*>(copy->data());
  return FromBinary(std::move(copy), data, size, name);
}

ORBVocabulary ORBVocabulary::FromBinary(std::shared_ptr<const void> owner, const char* data,
                                        std::size_t size, const std::string& path) {
  BinaryHeader h{};
  if (size < sizeof(h) || std::memcmp(data, kBinaryMagic, sizeof(kBinaryMagic)) != 0) {
    throw std::runtime_error(path + ": not an sfgslam binary vocabulary (bad magic)");
  }
  std::memcpy(&h, data, sizeof(h));
  if (h.version != kBinaryVersion) {
    throw std::runtime_error(path + ": binary vocabulary version " + std::to_string(h.version) +
                             ", this build reads version " + std::to_string(kBinaryVersion));
  }
  if (h.k < 2 || h.k > kMaxBranching || h.L < 1 || h.L > kMaxLevels || h.scoring != kScoringL1 ||
      h.weighting != kWeightingTfIdf || h.nodes < 2 || h.nodes > UINT32_MAX || h.words == 0 ||
      h.words >= h.nodes) {
    throw std::runtime_error(path + ": corrupt header (k, L, scoring, weighting or counts)");
  }
  const std::size_t n = h.nodes, w = h.words;
  const BinaryLayout at(n, w);
  if (size != at.end) {
    throw std::runtime_error(path + ": truncated or oversized (" + std::to_string(size) +
                             " bytes, " + std::to_string(at.end) + " expected for " +
                             std::to_string(n) + " nodes)");
  }
  ORBVocabulary voc;
  voc.k_ = static_cast<int>(h.k);
  voc.L_ = static_cast<int>(h.L);
  voc.scoring_ = static_cast<int>(h.scoring);
  voc.weighting_ = static_cast<int>(h.weighting);
  voc.nodeCount_ = n;
  voc.wordCount_ = w;
  const char* base = data;
  voc.weight_ = reinterpret_cast<const double*>(base + at.weight);
  voc.parent_ = reinterpret_cast<const NodeId*>(base + at.parent);
  voc.childStart_ = reinterpret_cast<const uint32_t*>(base + at.childStart);
  voc.childList_ = reinterpret_cast<const NodeId*>(base + at.childList);
  voc.wordOfNode_ = reinterpret_cast<const WordId*>(base + at.wordOfNode);
  voc.words_ = reinterpret_cast<const NodeId*>(base + at.words);
  voc.descriptors_ = reinterpret_cast<const uint8_t*>(base + at.descriptors);
  voc.isLeaf_ = reinterpret_cast<const uint8_t*>(base + at.isLeaf);
  voc.mapping_ = std::move(owner);

  // Everything a descent or a save reads is checked, so that a damaged file is an error
  // rather than an out-of-bounds read: a tree (each node's parent precedes it), children
  // lists that are exactly the inverse of the parents, leaves <-> words one to one.
  auto corrupt = [&](const std::string& what) {
    throw std::runtime_error(path + ": corrupt binary vocabulary (" + what + ")");
  };
  if (voc.isLeaf_[0] != 0 || voc.parent_[0] != 0 || voc.childStart_[0] != 0 ||
      voc.childStart_[n] != n - 1) {
    corrupt("root");
  }
  std::size_t leaves = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const uint32_t from = voc.childStart_[i], to = voc.childStart_[i + 1];
    if (to < from || to > n - 1 || voc.isLeaf_[i] > 1 || (voc.isLeaf_[i] == 1) != (from == to) ||
        !std::isfinite(voc.weight_[i]) || (i > 0 && voc.parent_[i] >= i)) {
      corrupt("node " + std::to_string(i));
    }
    NodeId previous = 0;
    for (uint32_t c = from; c < to; ++c) {
      const NodeId child = voc.childList_[c];
      if (child >= n || child <= previous || voc.parent_[child] != i) {
        corrupt("children of node " + std::to_string(i));
      }
      previous = child;
    }
    leaves += voc.isLeaf_[i];
  }
  if (leaves != w) corrupt("word count");
  for (std::size_t j = 0; j < w; ++j) {
    const NodeId leaf = voc.words_[j];
    if (leaf >= n || !voc.isLeaf_[leaf] || voc.wordOfNode_[leaf] != j) corrupt("word " + std::to_string(j));
  }
  return voc;
}

void ORBVocabulary::Index(const std::string& what) {
  Arrays& a = owned_;
  const std::size_t n = a.parent.size();
  a.isLeaf[0] = 0;
  a.childStart.assign(n + 1, 0);
  for (std::size_t i = 1; i < n; ++i) ++a.childStart[a.parent[i] + 1];
  for (std::size_t i = 0; i < n; ++i) a.childStart[i + 1] += a.childStart[i];
  a.childList.resize(n - 1);
  NodeArray<uint32_t> fill(a.childStart.begin(), a.childStart.end() - 1);
  for (std::size_t i = 1; i < n; ++i) a.childList[fill[a.parent[i]]++] = static_cast<NodeId>(i);
  a.words.clear();
  a.words.reserve(static_cast<std::size_t>(std::count(a.isLeaf.begin(), a.isLeaf.end(), 1)));
  a.wordOfNode.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const bool hasChildren = a.childStart[i + 1] > a.childStart[i];
    if (a.isLeaf[i] && hasChildren) {
      throw std::runtime_error(what + ": node " + std::to_string(i) + " is a leaf with children");
    }
    if (!a.isLeaf[i] && !hasChildren) {
      throw std::runtime_error(what + ": node " + std::to_string(i) + " is not a leaf but has no children");
    }
    // Inner nodes get 0 too: the array is written whole, as the binary format stores it.
    a.wordOfNode[i] = a.isLeaf[i] ? static_cast<WordId>(a.words.size()) : 0;
    if (a.isLeaf[i]) a.words.push_back(static_cast<NodeId>(i));
  }
  nodeCount_ = n;
  wordCount_ = a.words.size();
  parent_ = a.parent.data();
  isLeaf_ = a.isLeaf.data();
  descriptors_ = a.descriptors.data();
  weight_ = a.weight.data();
  childStart_ = a.childStart.data();
  childList_ = a.childList.data();
  wordOfNode_ = a.wordOfNode.data();
  words_ = a.words.data();
}

// --- saving ---------------------------------------------------------------------------

void ORBVocabulary::Save(const std::string& path) const {
  auto endsWith = [&](const char* ext) {
    const std::size_t n = std::strlen(ext);
    return path.size() >= n && path.compare(path.size() - n, n, ext) == 0;
  };
  if (endsWith(".bin")) {
    SaveBinary(path);
  } else if (endsWith(".txt")) {
    SaveText(path);
  } else {
    throw std::runtime_error(path + ": unknown vocabulary extension (use .txt or .bin)");
  }
}

void ORBVocabulary::SaveText(const std::string& path) const {
  if (Empty()) throw std::runtime_error(path + ": refusing to save an empty vocabulary");
  const std::size_t n = NodeCount();
  const unsigned workers = Workers(n * 128);  // ~128 bytes per line on average
  // Longest line: a 10-digit parent, the leaf flag, 32 three-digit bytes, a 24-character
  // double, separators and the newline.
  constexpr std::size_t kMaxLine = 10 + 2 + kDescriptorBytes * 4 + 1 + 24 + 1;
  std::vector<std::string> parts(workers);
  Parallel(workers, [&](unsigned w) {
    const std::size_t from = 1 + (n - 1) * w / workers, to = 1 + (n - 1) * (w + 1) / workers;
    std::string& out = parts[w];
    out.resize((to - from) * kMaxLine);
    char* p = out.data();
    char* const limit = out.data() + out.size();
    for (std::size_t i = from; i < to; ++i) {
      p = std::to_chars(p, limit, parent_[i]).ptr;
      *p++ = ' ';
      *p++ = isLeaf_[i] ? '1' : '0';
      const uint8_t* d = &descriptors_[i * kDescriptorBytes];
      for (int b = 0; b < kDescriptorBytes; ++b) {
        *p++ = ' ';
        p = std::to_chars(p, limit, static_cast<unsigned>(d[b])).ptr;
      }
      *p++ = ' ';
      // Shortest representation that reads back to the same double: lossless.
      p = std::to_chars(p, limit, weight_[i]).ptr;
      *p++ = '\n';
    }
    out.resize(static_cast<std::size_t>(p - out.data()));
  });
  const std::string partial = path + ".partial";
  File f = Open(partial, "wb");
  const std::string header = std::to_string(k_) + " " + std::to_string(L_) + " " +
                             std::to_string(scoring_) + " " + std::to_string(weighting_) + "\n";
  bool ok = std::fwrite(header.data(), 1, header.size(), f.get()) == header.size();
  for (const std::string& part : parts) {
    ok = ok && std::fwrite(part.data(), 1, part.size(), f.get()) == part.size();
  }
  Commit(std::move(f), ok, partial, path);
}

void ORBVocabulary::SaveBinary(const std::string& path) const {
  if (Empty()) throw std::runtime_error(path + ": refusing to save an empty vocabulary");
  const std::size_t n = nodeCount_, w = wordCount_;
  BinaryHeader h{};
  std::memcpy(h.magic, kBinaryMagic, sizeof(h.magic));
  h.version = kBinaryVersion;
  h.k = static_cast<uint32_t>(k_);
  h.L = static_cast<uint32_t>(L_);
  h.scoring = static_cast<uint32_t>(scoring_);
  h.weighting = static_cast<uint32_t>(weighting_);
  h.nodes = n;
  h.words = w;
  const std::string partial = path + ".partial";
  File f = Open(partial, "wb");
  auto put = [&](const void* data, std::size_t bytes) {
    return std::fwrite(data, 1, bytes, f.get()) == bytes;
  };
  const bool ok = put(&h, sizeof(h)) && put(weight_, 8 * n) && put(parent_, 4 * n) &&
                  put(childStart_, 4 * (n + 1)) && put(childList_, 4 * (n - 1)) &&
                  put(wordOfNode_, 4 * n) && put(words_, 4 * w) &&
                  put(descriptors_, kDescriptorBytes * n) && put(isLeaf_, n);
  Commit(std::move(f), ok, partial, path);
}

bool ORBVocabulary::operator==(const ORBVocabulary& o) const {
  const std::size_t n = nodeCount_;
  return k_ == o.k_ && L_ == o.L_ && scoring_ == o.scoring_ && weighting_ == o.weighting_ &&
         n == o.nodeCount_ && std::equal(parent_, parent_ + n, o.parent_) &&
         std::equal(isLeaf_, isLeaf_ + n, o.isLeaf_) &&
         std::equal(descriptors_, descriptors_ + kDescriptorBytes * n, o.descriptors_) &&
         std::equal(weight_, weight_ + n, o.weight_);
}

// --- bag of words ---------------------------------------------------------------------

WordId ORBVocabulary::Quantize(const uint8_t* descriptor, WordValue* weight, NodeId* ancestor,
                               int levelsUp) const {
  const int ancestorLevel = L_ - levelsUp;
  NodeId node = 0;
  NodeId atLevel = 0;
  for (int level = 1; !isLeaf_[node]; ++level) {
    NodeId best = childList_[childStart_[node]];
    int bestDistance = INT32_MAX;
    for (uint32_t c = childStart_[node]; c < childStart_[node + 1]; ++c) {
      const NodeId child = childList_[c];
      const int d = Hamming(descriptor, &descriptors_[child * kDescriptorBytes]);
      if (d < bestDistance) {  // ties: the first child, as DBoW2
        bestDistance = d;
        best = child;
      }
    }
    node = best;
    if (level <= ancestorLevel) atLevel = node;  // a shallow branch ends at its leaf
  }
  if (weight) *weight = weight_[node];
  if (ancestor) *ancestor = atLevel;
  return wordOfNode_[node];
}

namespace {
void CheckDescriptors(const cv::Mat& descriptors) {
  if (!descriptors.empty() &&
      (descriptors.type() != CV_8UC1 || descriptors.cols != ORBVocabulary::kDescriptorBytes)) {
    throw std::invalid_argument("descriptors must be N x 32 CV_8U, got " +
                                std::to_string(descriptors.rows) + " x " +
                                std::to_string(descriptors.cols) + " of type " +
                                std::to_string(descriptors.type()));
  }
}

void NormalizeL1(BowVector& bow) {
  double norm = 0;
  for (const auto& [word, value] : bow) norm += std::abs(value);
  if (norm > 0) {
    for (auto& entry : bow) entry.second /= norm;
  }
}
}  // namespace

void ORBVocabulary::Transform(const cv::Mat& descriptors, BowVector& bow, FeatureVector& features,
                              int levelsUp) const {
  Transform(descriptors, {}, bow, features, levelsUp);
}

void ORBVocabulary::Transform(const cv::Mat& descriptors, const std::vector<bool>& skip,
                              BowVector& bow, FeatureVector& features, int levelsUp) const {
  CheckDescriptors(descriptors);
  if (!skip.empty() && skip.size() != static_cast<std::size_t>(descriptors.rows))
    throw std::invalid_argument("Transform: one skip flag per descriptor expected");
  bow.clear();
  features.clear();
  if (Empty()) throw std::logic_error("Transform on an empty vocabulary");
  for (int i = 0; i < descriptors.rows; ++i) {
    if (!skip.empty() && skip[i]) continue;
    WordValue w = 0;
    NodeId ancestor = 0;
    const WordId word = Quantize(descriptors.ptr<uint8_t>(i), &w, &ancestor, levelsUp);
    if (w > 0) {  // a word of weight 0 (seen in every training image) carries nothing
      bow[word] += w;
      features[ancestor].push_back(static_cast<unsigned>(i));
    }
  }
  NormalizeL1(bow);
}

double ORBVocabulary::Score(const BowVector& a, const BowVector& b) {
  double na = 0, nb = 0;
  for (const auto& e : a) na += std::abs(e.second);
  for (const auto& e : b) nb += std::abs(e.second);
  if (na == 0 || nb == 0) return 0;
  // Only common words change |x - y| from |x| + |y|: 1 - 0.5 |a - b|_1 becomes
  // -0.5 * sum over common words of (|x - y| - |x| - |y|).
  double sum = 0;
  auto ia = a.begin(), ib = b.begin();
  while (ia != a.end() && ib != b.end()) {
    if (ia->first < ib->first) {
      ++ia;
    } else if (ib->first < ia->first) {
      ++ib;
    } else {
      const double x = ia->second / na, y = ib->second / nb;
      sum += std::abs(x - y) - std::abs(x) - std::abs(y);
      ++ia;
      ++ib;
    }
  }
  return std::clamp(-0.5 * sum, 0.0, 1.0);
}

// --- training -------------------------------------------------------------------------

namespace {

// Members at which a k-medians step splits its assignment over the cores: below, the
// threads cost more than they save.
constexpr std::size_t kMinParallelMembers = 20000;

// Per-cluster counts of each of the 256 bits over the members assigned to it. Bits are
// added eight at a time: a byte is spread into eight 8-bit lanes of a 64-bit word (lane j
// = bit 7 - j, most significant first) and lanes are flushed to 32-bit counters before
// they can overflow, 32 additions per descriptor instead of 256.
class BitCounts {
 public:
  static constexpr int kBits = ORBVocabulary::kDescriptorBytes * 8;
  static constexpr uint32_t kLaneMax = 255;

  explicit BitCounts(std::size_t clusters)
      : count(clusters * kBits), size(clusters), lanes_(clusters * 32), pending_(clusters) {}

  void Clear() {
    std::fill(count.begin(), count.end(), 0);
    std::fill(size.begin(), size.end(), 0);
    std::fill(lanes_.begin(), lanes_.end(), 0);
    std::fill(pending_.begin(), pending_.end(), 0);
  }
  void Add(std::size_t c, const uint8_t* row) {
    uint64_t* lane = &lanes_[c * 32];
    for (int b = 0; b < 32; ++b) lane[b] += Spread()[row[b]];
    ++size[c];
    if (++pending_[c] == kLaneMax) Flush(c);
  }
  void FlushAll() {
    for (std::size_t c = 0; c < size.size(); ++c) Flush(c);
  }
  void Merge(const BitCounts& o) {
    for (std::size_t i = 0; i < count.size(); ++i) count[i] += o.count[i];
    for (std::size_t c = 0; c < size.size(); ++c) size[c] += o.size[c];
  }

  std::vector<uint32_t> count;  // cluster x bit (byte-major, most significant bit first)
  std::vector<uint32_t> size;   // members per cluster

 private:
  static const std::array<uint64_t, 256>& Spread() {
    static const std::array<uint64_t, 256> table = [] {
      std::array<uint64_t, 256> t{};
      for (int v = 0; v < 256; ++v) {
        for (int j = 0; j < 8; ++j) {
          if ((v >> (7 - j)) & 1) t[v] |= uint64_t{1} << (8 * j);
        }
      }
      return t;
    }();
    return table;
  }
  void Flush(std::size_t c) {
    uint64_t* lane = &lanes_[c * 32];
    uint32_t* out = &count[c * kBits];
    for (int b = 0; b < 32; ++b) {
      for (int j = 0; j < 8; ++j) out[b * 8 + j] += (lane[b] >> (8 * j)) & 0xff;
      lane[b] = 0;
    }
    pending_[c] = 0;
  }

  std::vector<uint64_t> lanes_;
  std::vector<uint32_t> pending_;
};

// Hierarchical k-medians over rows of a packed N x 32 descriptor array.
class KMediansTree {
 public:
  KMediansTree(const std::vector<uint8_t>& data, int k, int levels, unsigned seed)
      : data_(data), k_(k), levels_(levels), rng_(seed) {}

  std::vector<NodeId> parent{0};
  std::vector<uint8_t> isLeaf{0};
  std::vector<uint8_t> descriptors = std::vector<uint8_t>(ORBVocabulary::kDescriptorBytes, 0);

  // Clusters `members` into up to k children of `node` (at depth `level` - 1) and
  // recurses while the children are above the leaves and hold more than one descriptor.
  void Grow(NodeId node, const std::vector<uint32_t>& members, int level) {
    std::vector<std::vector<uint32_t>> clusters;
    std::vector<uint8_t> centers;
    Cluster(members, clusters, centers);
    const NodeId first = static_cast<NodeId>(parent.size());
    for (std::size_t c = 0; c < clusters.size(); ++c) {
      parent.push_back(node);
      isLeaf.push_back(1);
      descriptors.insert(descriptors.end(), centers.begin() + c * kBytes,
                         centers.begin() + (c + 1) * kBytes);
    }
    if (level >= levels_) return;
    for (std::size_t c = 0; c < clusters.size(); ++c) {
      if (clusters[c].size() > 1) {
        isLeaf[first + c] = 0;
        Grow(static_cast<NodeId>(first + c), clusters[c], level + 1);
      }
    }
  }

 private:
  static constexpr int kBytes = ORBVocabulary::kDescriptorBytes;

  static double Squared(int d) { return static_cast<double>(d) * d; }

  const uint8_t* Row(uint32_t i) const { return &data_[static_cast<std::size_t>(i) * kBytes]; }

  // Uniform double in [0, 1) from the 64-bit generator (the same on every platform,
  // unlike std::uniform_real_distribution).
  double Uniform() { return static_cast<double>(rng_() >> 11) * 0x1.0p-53; }

  void Cluster(const std::vector<uint32_t>& members, std::vector<std::vector<uint32_t>>& clusters,
               std::vector<uint8_t>& centers) {
    const std::size_t n = members.size();
    if (n <= static_cast<std::size_t>(k_)) {  // one cluster per descriptor (DBoW2)
      for (uint32_t m : members) {
        clusters.push_back({m});
        centers.insert(centers.end(), Row(m), Row(m) + kBytes);
      }
      return;
    }
    // k-means++ seeding: the next center is drawn with probability ~ D(x)^2.
    std::vector<uint32_t> seeds{members[static_cast<std::size_t>(Uniform() * n)]};
    std::vector<double> d2(n);
    for (std::size_t i = 0; i < n; ++i) d2[i] = Squared(Hamming(Row(members[i]), Row(seeds[0])));
    while (seeds.size() < static_cast<std::size_t>(k_)) {
      const double total = std::accumulate(d2.begin(), d2.end(), 0.0);
      if (total == 0) break;  // every descriptor equals a seed: fewer distinct clusters
      double r = Uniform() * total;
      std::size_t pick = 0;
      while (pick + 1 < n && (r -= d2[pick]) >= 0) ++pick;
      while (d2[pick] == 0) pick = (pick + n - 1) % n;  // r landed on a zero at the end
      seeds.push_back(members[pick]);
      for (std::size_t i = 0; i < n; ++i) {
        d2[i] = std::min(d2[i], Squared(Hamming(Row(members[i]), Row(seeds.back()))));
      }
    }
    const std::size_t kc = seeds.size();
    centers.resize(kc * kBytes);
    for (std::size_t c = 0; c < kc; ++c) std::memcpy(&centers[c * kBytes], Row(seeds[c]), kBytes);

    std::vector<uint32_t> assign(n, UINT32_MAX);
    // Above kMinParallelMembers the assignment and the bit counts are split over the
    // cores; each part counts into its own table and the tables are summed, so the
    // result does not depend on the split.
    const unsigned parts =
        n >= kMinParallelMembers ? std::max(1u, std::thread::hardware_concurrency()) : 1u;
    std::vector<BitCounts> tables(parts, BitCounts(kc));
    std::vector<char> changedIn(parts, 0);
    for (int round = 0; round < kMaxKMediansRounds; ++round) {
      Parallel(parts, [&](unsigned part) {
        const std::size_t from = n * part / parts, to = n * (part + 1) / parts;
        BitCounts& t = tables[part];
        t.Clear();
        bool changed = false;
        for (std::size_t i = from; i < to; ++i) {
          const uint8_t* row = Row(members[i]);
          uint32_t best = 0;
          int bestD = INT32_MAX;
          for (std::size_t c = 0; c < kc; ++c) {
            const int d = Hamming(row, &centers[c * kBytes]);
            if (d < bestD) {
              bestD = d;
              best = static_cast<uint32_t>(c);
            }
          }
          changed = changed || assign[i] != best;
          assign[i] = best;
          t.Add(best, row);
        }
        t.FlushAll();
        changedIn[part] = changed;
      });
      if (std::none_of(changedIn.begin(), changedIn.end(), [](char c) { return c != 0; })) break;
      for (unsigned part = 1; part < parts; ++part) tables[0].Merge(tables[part]);
      // Median of binary vectors: each bit set when more than half the members have it.
      const BitCounts& t = tables[0];
      for (std::size_t c = 0; c < kc; ++c) {
        if (t.size[c] == 0) continue;  // an emptied cluster keeps its center
        uint8_t* center = &centers[c * kBytes];
        std::memset(center, 0, kBytes);
        for (int b = 0; b < kBytes * 8; ++b) {
          if (2 * t.count[c * kBytes * 8 + b] > t.size[c]) {
            center[b >> 3] |= static_cast<uint8_t>(1u << (7 - (b & 7)));
          }
        }
      }
    }
    // Keep the non-empty clusters, in center order.
    std::vector<std::vector<uint32_t>> all(kc);
    for (std::size_t i = 0; i < n; ++i) all[assign[i]].push_back(members[i]);
    std::vector<uint8_t> kept;
    for (std::size_t c = 0; c < kc; ++c) {
      if (all[c].empty()) continue;
      clusters.push_back(std::move(all[c]));
      kept.insert(kept.end(), centers.begin() + c * kBytes, centers.begin() + (c + 1) * kBytes);
    }
    centers.swap(kept);
  }

  const std::vector<uint8_t>& data_;
  int k_, levels_;
  std::mt19937_64 rng_;
};

}  // namespace

ORBVocabulary ORBVocabulary::Train(const std::vector<cv::Mat>& documents, const TrainOptions& options) {
  if (options.k < 2 || options.k > kMaxBranching || options.levels < 1 ||
      options.levels > kMaxLevels) {
    throw std::invalid_argument("vocabulary training: need 2 <= k <= " +
                                std::to_string(kMaxBranching) + " and 1 <= levels <= " +
                                std::to_string(kMaxLevels));
  }
  std::vector<uint8_t> data;
  for (const cv::Mat& doc : documents) {
    CheckDescriptors(doc);
    for (int r = 0; r < doc.rows; ++r) data.insert(data.end(), doc.ptr<uint8_t>(r), doc.ptr<uint8_t>(r) + kDescriptorBytes);
  }
  const std::size_t total = data.size() / kDescriptorBytes;
  if (total == 0) throw std::invalid_argument("vocabulary training: no descriptors");
  if (total > UINT32_MAX) throw std::invalid_argument("vocabulary training: too many descriptors");

  KMediansTree tree(data, options.k, options.levels, options.seed);
  std::vector<uint32_t> all(total);
  std::iota(all.begin(), all.end(), 0u);
  tree.Grow(0, all, 1);

  ORBVocabulary voc;
  voc.k_ = options.k;
  voc.L_ = options.levels;
  Arrays& a = voc.owned_;
  a.parent.assign(tree.parent.begin(), tree.parent.end());
  a.isLeaf.assign(tree.isLeaf.begin(), tree.isLeaf.end());
  a.descriptors.assign(tree.descriptors.begin(), tree.descriptors.end());
  a.weight.assign(a.parent.size(), 0.0);
  voc.Index("trained vocabulary");

  // idf = ln(N_docs / N_docs_with_word) over the training images, by descending the tree
  // as Transform does; a word no image reaches keeps weight 0.
  std::vector<uint32_t> docsWithWord(voc.WordCount(), 0);
  std::vector<uint32_t> lastDoc(voc.WordCount(), UINT32_MAX);
  for (std::size_t d = 0; d < documents.size(); ++d) {
    for (int r = 0; r < documents[d].rows; ++r) {
      const WordId w = voc.Quantize(documents[d].ptr<uint8_t>(r), nullptr, nullptr, 0);
      if (lastDoc[w] != d) {
        lastDoc[w] = static_cast<uint32_t>(d);
        ++docsWithWord[w];
      }
    }
  }
  for (WordId w = 0; w < voc.WordCount(); ++w) {
    if (docsWithWord[w] > 0) {
      a.weight[a.words[w]] = std::log(static_cast<double>(documents.size()) / docsWithWord[w]);
    }
  }
  return voc;
}

}  // namespace sfgslam
