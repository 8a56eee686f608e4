// The coders inside a .hvrl block (000 §5.3; docs/hvrl.md has the streams and their measured
// sizes): canonical Huffman codes, integers as bit-length classes plus raw bits, run-length coded
// bit streams, the sequence coder for a block's voxel positions and the two-scheme difference
// coder for gradient codes. Positions are extraction-grid voxel coordinates.
#include <algorithm>
#include <array>
#include <bit>
#include <limits>
#include <queue>

#include <zlib.h>

#include "core/errors.h"
#include "core/memory_budget.h"
#include "voxellist/codec.h"

namespace hvr::voxellist::codec {

namespace {

[[noreturn]] void corrupt(const std::string& what) { throw InputError(what); }

// Bits most significant first, so that a canonical code is read one bit at a time.
class BitWriter {
 public:
  void put_bit(unsigned b) {
    acc_ = static_cast<std::uint8_t>((acc_ << 1) | (b & 1u));
    if (++fill_ == 8) {
      bytes_.push_back(static_cast<char>(acc_));
      acc_ = 0;
      fill_ = 0;
    }
  }
  void put(std::uint32_t value, int bits) {
    for (int i = bits - 1; i >= 0; --i) put_bit((value >> i) & 1u);
  }
  std::string finish() {
    if (fill_ > 0) bytes_.push_back(static_cast<char>(acc_ << (8 - fill_)));
    acc_ = 0;
    fill_ = 0;
    return std::move(bytes_);
  }

 private:
  std::string bytes_;
  std::uint8_t acc_ = 0;
  int fill_ = 0;
};

class BitReader {
 public:
  explicit BitReader(std::string_view bytes) : bytes_(bytes), bits_(bytes.size() * 8) {}
  unsigned bit() {
    if (pos_ >= bits_) corrupt("a stream ends early");
    const unsigned b = (static_cast<unsigned char>(bytes_[pos_ >> 3]) >> (7 - (pos_ & 7))) & 1u;
    ++pos_;
    return b;
  }
  std::uint32_t get(int bits) {
    std::uint32_t v = 0;
    for (int i = 0; i < bits; ++i) v = (v << 1) | bit();
    return v;
  }
  // What an encoder leaves after its last symbol: fewer than 8 zero bits.
  void expect_end() {
    if (bits_ - pos_ >= 8) corrupt("a stream has data after its last symbol");
    while (pos_ < bits_)
      if (bit()) corrupt("a stream has data after its last symbol");
  }

 private:
  std::string_view bytes_;
  std::size_t bits_, pos_ = 0;
};

int width_of(std::uint64_t v) { return static_cast<int>(std::bit_width(v)); }

constexpr int kMaxCodeLength = 24;

// A canonical Huffman code over symbols [0, alphabet). A field with one symbol in use costs no
// bits per symbol; one with none cannot be read.
class Huffman {
 public:
  Huffman() = default;

  static Huffman from_counts(const std::vector<std::uint64_t>& counts) {
    Huffman h;
    h.alphabet_ = static_cast<std::uint32_t>(counts.size());
    std::vector<std::uint32_t> used;
    for (std::uint32_t s = 0; s < counts.size(); ++s)
      if (counts[s] > 0) used.push_back(s);
    if (used.size() == 1) h.single_ = static_cast<std::int64_t>(used[0]);
    if (used.size() <= 1) return h;
    // Nodes 0..n-1 are the used symbols, then the merged ones; ties go to the lower index, so the
    // code does not depend on the priority queue's implementation.
    const std::size_t n = used.size();
    std::vector<std::uint64_t> weight(2 * n - 1);
    std::vector<std::uint32_t> parent(2 * n - 1, 0);
    using Item = std::pair<std::uint64_t, std::uint32_t>;
    std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
    for (std::size_t i = 0; i < n; ++i) {
      weight[i] = counts[used[i]];
      queue.push({weight[i], static_cast<std::uint32_t>(i)});
    }
    std::uint32_t next = static_cast<std::uint32_t>(n);
    while (queue.size() > 1) {
      const Item a = queue.top();
      queue.pop();
      const Item b = queue.top();
      queue.pop();
      weight[next] = a.first + b.first;
      parent[a.second] = parent[b.second] = next;
      queue.push({weight[next], next});
      ++next;
    }
    std::vector<int> depth(2 * n - 1, 0);
    for (std::size_t i = 2 * n - 2; i-- > 0;) depth[i] = depth[parent[i]] + 1;
    std::vector<std::uint8_t> lengths(counts.size(), 0);
    int longest = 0;
    for (std::size_t i = 0; i < n; ++i) longest = std::max(longest, depth[i]);
    if (longest > kMaxCodeLength) {
      // Clamp, then lengthen the longest codes below the limit until the Kraft sum fits again.
      for (std::size_t i = 0; i < n; ++i) depth[i] = std::min(depth[i], kMaxCodeLength);
      std::uint64_t kraft = 0;
      for (std::size_t i = 0; i < n; ++i) kraft += std::uint64_t{1} << (kMaxCodeLength - depth[i]);
      while (kraft > (std::uint64_t{1} << kMaxCodeLength)) {
        std::size_t pick = n;
        for (std::size_t i = 0; i < n; ++i)
          if (depth[i] < kMaxCodeLength && (pick == n || depth[i] > depth[pick])) pick = i;
        kraft -= std::uint64_t{1} << (kMaxCodeLength - depth[pick] - 1);
        ++depth[pick];
      }
    }
    for (std::size_t i = 0; i < n; ++i) lengths[used[i]] = static_cast<std::uint8_t>(depth[i]);
    h.assign(std::move(lengths));
    return h;
  }

  // The table: 2 bits of kind (empty, one symbol, lengths), then the symbol or the lengths of the
  // symbols up to the last one used ('0', or '1' and 5 bits of length - 1).
  void write(BitWriter& w) const {
    const int index_bits = width_of(alphabet_);
    if (single_ >= 0) {
      w.put(1, 2);
      w.put(static_cast<std::uint32_t>(single_), index_bits);
      return;
    }
    if (lengths_.empty()) {
      w.put(0, 2);
      return;
    }
    w.put(2, 2);
    std::uint32_t end = alphabet_;
    while (end > 0 && lengths_[end - 1] == 0) --end;
    w.put(end, index_bits);
    for (std::uint32_t s = 0; s < end; ++s) {
      if (lengths_[s] == 0) {
        w.put_bit(0);
      } else {
        w.put_bit(1);
        w.put(lengths_[s] - 1u, 5);
      }
    }
  }

  static Huffman read(BitReader& r, std::uint32_t alphabet) {
    Huffman h;
    h.alphabet_ = alphabet;
    const int index_bits = width_of(alphabet);
    const std::uint32_t kind = r.get(2);
    if (kind == 0) return h;
    if (kind == 1) {
      const std::uint32_t s = r.get(index_bits);
      if (s >= alphabet) corrupt("a code table names a symbol beyond its alphabet");
      h.single_ = s;
      return h;
    }
    if (kind != 2) corrupt("a code table has an unknown kind");
    const std::uint32_t end = r.get(index_bits);
    if (end > alphabet) corrupt("a code table is longer than its alphabet");
    std::vector<std::uint8_t> lengths(alphabet, 0);
    for (std::uint32_t s = 0; s < end; ++s)
      if (r.bit()) {
        const std::uint32_t len = r.get(5) + 1;
        if (len > kMaxCodeLength) corrupt("a code table has a code longer than 24 bits");
        lengths[s] = static_cast<std::uint8_t>(len);
      }
    std::uint64_t kraft = 0;
    int used = 0;
    for (const std::uint8_t l : lengths)
      if (l) kraft += std::uint64_t{1} << (kMaxCodeLength - l), ++used;
    if (kraft > (std::uint64_t{1} << kMaxCodeLength)) corrupt("a code table is over-subscribed");
    if (used < 2) corrupt("a code table lists fewer than two codes");
    h.assign(std::move(lengths));
    return h;
  }

  void put(BitWriter& w, std::uint32_t s) const {
    if (single_ >= 0) return;
    w.put(codes_[s], lengths_[s]);
  }

  std::uint32_t get(BitReader& r) const {
    if (single_ >= 0) return static_cast<std::uint32_t>(single_);
    if (lengths_.empty()) corrupt("a stream reads a field that holds no symbols");
    // Canonical decoding: the codes of each length are consecutive, in symbol order.
    std::uint32_t code = 0, first = 0, index = 0;
    for (int len = 1; len <= kMaxCodeLength; ++len) {
      code |= r.bit();
      const std::uint32_t count = count_[static_cast<std::size_t>(len)];
      if (code - first < count) return sorted_[index + (code - first)];
      index += count;
      first = (first + count) << 1;
      code <<= 1;
    }
    corrupt("a stream holds a code its table does not have");
  }

  // Bits per symbol (0 for unused ones).
  int length(std::uint32_t s) const { return single_ >= 0 ? 0 : lengths_.empty() ? 0 : lengths_[s]; }
  bool has(std::uint32_t s) const { return single_ >= 0 ? static_cast<std::uint32_t>(single_) == s : !lengths_.empty() && lengths_[s] > 0; }

 private:
  void assign(std::vector<std::uint8_t> lengths) {
    lengths_ = std::move(lengths);
    count_.fill(0);
    for (const std::uint8_t l : lengths_)
      if (l) ++count_[l];
    std::array<std::uint32_t, kMaxCodeLength + 2> offset{};
    for (int len = 1; len <= kMaxCodeLength; ++len) offset[len + 1] = offset[len] + count_[static_cast<std::size_t>(len)];
    sorted_.assign(offset[kMaxCodeLength + 1], 0);
    codes_.assign(lengths_.size(), 0);
    std::array<std::uint32_t, kMaxCodeLength + 1> next_code{};
    std::uint32_t code = 0;
    for (int len = 1; len <= kMaxCodeLength; ++len) {
      code = (code + count_[static_cast<std::size_t>(len - 1)]) << 1;
      next_code[static_cast<std::size_t>(len)] = code;
    }
    for (std::uint32_t s = 0; s < lengths_.size(); ++s) {
      const std::uint8_t l = lengths_[s];
      if (!l) continue;
      sorted_[offset[l]++] = s;
      codes_[s] = next_code[l]++;
    }
  }

  std::uint32_t alphabet_ = 0;
  std::int64_t single_ = -1;
  std::vector<std::uint8_t> lengths_;
  std::vector<std::uint32_t> codes_;
  std::array<std::uint32_t, kMaxCodeLength + 1> count_{};
  std::vector<std::uint32_t> sorted_;
};

// Unsigned integers: the bit length (0..32) Huffman coded, then the bits below the leading one raw
// (the JPEG DC scheme), so any 32-bit value is codable and small ones are cheap.
constexpr std::uint32_t kIntegerAlphabet = 33;

std::uint32_t zigzag(std::int64_t v) {
  return static_cast<std::uint32_t>(v >= 0 ? 2 * v : -2 * v - 1);
}
std::int64_t unzigzag(std::uint32_t u) {
  return (u & 1u) ? -static_cast<std::int64_t>(u >> 1) - 1 : static_cast<std::int64_t>(u >> 1);
}

// Fields of symbols (or integers), each with its own code built from what was put into it; the
// stream is every field's table, then the symbols in the order they were put.
class SymbolWriter {
 public:
  // alphabet 0: an integer field.
  explicit SymbolWriter(std::vector<std::uint32_t> alphabets) : alphabets_(std::move(alphabets)) {
    for (std::uint32_t& a : alphabets_)
      if (a == 0) a = kIntegerAlphabet, integer_.push_back(1);
      else integer_.push_back(0);
    counts_.resize(alphabets_.size());
    for (std::size_t f = 0; f < alphabets_.size(); ++f) counts_[f].assign(alphabets_[f], 0);
  }
  void symbol(int field, std::uint32_t s) {
    ++counts_[static_cast<std::size_t>(field)][s];
    events_.push_back({static_cast<std::uint32_t>(field), s});
  }
  void integer(int field, std::uint32_t v) {
    const auto c = static_cast<std::uint32_t>(width_of(v));
    ++counts_[static_cast<std::size_t>(field)][c];
    events_.push_back({static_cast<std::uint32_t>(field), v});
  }
  std::string finish() const {
    BitWriter w;
    std::vector<Huffman> codes;
    for (const auto& c : counts_) codes.push_back(Huffman::from_counts(c));
    for (const Huffman& h : codes) h.write(w);
    for (const Event& e : events_) {
      const Huffman& h = codes[e.field];
      if (integer_[e.field]) {
        const int c = width_of(e.value);
        h.put(w, static_cast<std::uint32_t>(c));
        if (c >= 2) w.put(e.value & ((1u << (c - 1)) - 1u), c - 1);
      } else {
        h.put(w, e.value);
      }
    }
    return w.finish();
  }

 private:
  struct Event {
    std::uint32_t field, value;
  };
  std::vector<std::uint32_t> alphabets_;
  std::vector<std::uint8_t> integer_;
  std::vector<std::vector<std::uint64_t>> counts_;
  std::vector<Event> events_;
};

class SymbolReader {
 public:
  SymbolReader(std::string_view bytes, std::vector<std::uint32_t> alphabets) : reader_(bytes) {
    for (std::uint32_t a : alphabets) codes_.push_back(Huffman::read(reader_, a == 0 ? kIntegerAlphabet : a));
  }
  std::uint32_t symbol(int field) { return codes_[static_cast<std::size_t>(field)].get(reader_); }
  std::uint32_t integer(int field) {
    const std::uint32_t c = codes_[static_cast<std::size_t>(field)].get(reader_);
    if (c <= 1) return c;
    return (1u << (c - 1)) | reader_.get(static_cast<int>(c - 1));
  }
  void expect_end() { reader_.expect_end(); }

 private:
  BitReader reader_;
  std::vector<Huffman> codes_;
};

// A bit stream as alternating runs, 0s first (000 §5.3.1: steps and commands cluster). The first
// run may be empty; every later run is at least one bit, so it is coded as length - 1.
class RunWriter {
 public:
  void bit(unsigned b) {
    if (!started_) started_ = true;
    if (b == value_) {
      ++run_;
      return;
    }
    flush();
    value_ = b;
    run_ = 1;
  }
  std::string finish() {
    if (started_) flush();
    return out_.finish();
  }

 private:
  void flush() {
    out_.integer(first_ ? 0 : 1, static_cast<std::uint32_t>(first_ ? run_ : run_ - 1));
    first_ = false;
  }
  SymbolWriter out_{{0, 0}};
  unsigned value_ = 0;
  std::uint64_t run_ = 0;
  bool started_ = false, first_ = true;
};

class RunReader {
 public:
  explicit RunReader(std::string_view bytes) : in_(bytes, {0, 0}) {}
  unsigned bit() {
    if (!started_) {
      started_ = true;
      remaining_ = in_.integer(0);
    }
    while (remaining_ == 0) {
      value_ ^= 1u;
      remaining_ = std::uint64_t{in_.integer(1)} + 1;
    }
    --remaining_;
    return value_;
  }
  void expect_end() {
    if (remaining_ != 0) corrupt("a run-length stream has bits after the last one used");
    in_.expect_end();
  }

 private:
  SymbolReader in_;
  unsigned value_ = 0;
  std::uint64_t remaining_ = 0;
  bool started_ = false;
};


// Splits a payload of sub-streams prefixed by the sizes of all but the last.
std::vector<std::string_view> split(std::string_view payload, std::size_t parts) {
  const std::size_t head = 4 * (parts - 1);
  if (payload.size() < head) corrupt("a block is shorter than its stream table");
  std::vector<std::string_view> out;
  std::size_t at = head;
  for (std::size_t p = 0; p + 1 < parts; ++p) {
    const std::uint32_t size = get_u32(payload, 4 * p);
    if (size > payload.size() - at) corrupt("a block's stream table claims more bytes than it holds");
    out.push_back(payload.substr(at, size));
    at += size;
  }
  out.push_back(payload.substr(at));
  return out;
}

std::string join(const std::vector<std::string>& parts) {
  std::string out;
  for (std::size_t p = 0; p + 1 < parts.size(); ++p) put_u32(out, static_cast<std::uint32_t>(parts[p].size()));
  for (const std::string& p : parts) out += p;
  return out;
}

// ------------------------------------------------------------------------------------------------
// Positions (000 §5.3.1). Within a slice the voxels are walked as sequences: from a start, each
// step goes to (x + dx, y) or (x, y + dy) with (dx, dy) fixed for the sequence, one bit choosing;
// where neither is left, the sequence ends or restarts at the one other 4-neighbour it can have
// (its last voxel's predecessor is the third), with dx or dy inverted. A chain (a start and its
// restarts) begins at the first voxel not yet coded in raster order.
//
// Both ends track what the decoder knows of each cell: decoded, known empty (a refused preferred
// step, the free neighbours of a sequence's end, a refused restart, and every cell the raster scan
// passed before a start), or unknown; a decision with one possible outcome costs nothing. A start
// is coded as its rank among the unknown cells after the previous start that touch a decoded
// voxel of the slice or a voxel of the slice before (where leftovers of walked contours and the
// continuation of the surface lie), or, for the rare start elsewhere, as coordinate differences.

enum : std::uint8_t { kUnknown = 0, kPresent = 1, kDone = 2, kAbsent = 3 };
enum class Step : std::uint8_t { kNone, kX, kY };

// Stream fields.
enum PositionField { kChains, kNearRank, kFirstX, kFirstY, kNextDy, kNextDxSameRow, kNextDxNewRow, kPositionFields };
enum LengthField { kLengthFirst, kLengthRestart, kLengthFields };

class SliceMap {
 public:
  explicit SliceMap(const Box& box) : x0_(box.x0), y0_(box.y0), w_(box.x1 - box.x0 + 1), h_(box.y1 - box.y0 + 1) {
    const std::uint64_t cells = static_cast<std::uint64_t>(w_) * static_cast<std::uint64_t>(h_);
    check_memory(3 * cells, "hvrl: the slice maps of a position block");
    state_.assign(static_cast<std::size_t>(cells), kUnknown);
    near_.assign(static_cast<std::size_t>(cells), 0);
    below_.assign(static_cast<std::size_t>(cells), 0);
  }
  std::int64_t cells() const { return w_ * h_; }
  std::int64_t raster(std::int64_t x, std::int64_t y) const { return (y - y0_) * w_ + (x - x0_); }
  std::int64_t x_of(std::int64_t r) const { return x0_ + r % w_; }
  std::int64_t y_of(std::int64_t r) const { return y0_ + r / w_; }
  bool inside(std::int64_t x, std::int64_t y) const { return x >= x0_ && y >= y0_ && x < x0_ + w_ && y < y0_ + h_; }
  std::uint8_t get(std::int64_t x, std::int64_t y) const { return state_[index(x, y)]; }
  std::uint8_t at(std::int64_t r) const { return state_[static_cast<std::size_t>(r)]; }
  void set(std::int64_t x, std::int64_t y, std::uint8_t s) {
    const std::size_t i = index(x, y);
    if (state_[i] == kUnknown) touched_.push_back(i);
    state_[i] = s;
  }
  void set_at(std::int64_t r, std::uint8_t s) { set(x_of(r), y_of(r), s); }
  // A decoded voxel: its 8 neighbours now touch the decoded part of the slice.
  void done(std::int64_t x, std::int64_t y) {
    set(x, y, kDone);
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx)
        if ((dx || dy) && inside(x + dx, y + dy)) {
          const std::size_t i = index(x + dx, y + dy);
          if (near_[i]++ == 0) near_touched_.push_back(i);
        }
  }
  bool near(std::int64_t r) const { return near_[static_cast<std::size_t>(r)] || below_[static_cast<std::size_t>(r)]; }
  // A new slice: every cell unknown, and `previous` (the slice before, in this block) dilated by one.
  void begin_slice(std::span<const CodedVoxel> previous) {
    for (const std::size_t i : touched_) state_[i] = kUnknown;
    for (const std::size_t i : near_touched_) near_[i] = 0;
    for (const std::size_t i : below_touched_) below_[i] = 0;
    touched_.clear();
    near_touched_.clear();
    below_touched_.clear();
    for (const CodedVoxel& v : previous)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx)
          if (inside(v.x + dx, v.y + dy)) {
            const std::size_t i = index(v.x + dx, v.y + dy);
            if (!below_[i]) below_[i] = 1, below_touched_.push_back(i);
          }
  }
  // Decoder's view: a voxel may still come here.
  bool possible(std::int64_t x, std::int64_t y) const {
    if (!inside(x, y)) return false;
    const std::uint8_t s = get(x, y);
    return s == kUnknown || s == kPresent;
  }
  bool available(std::int64_t x, std::int64_t y) const { return inside(x, y) && get(x, y) == kPresent; }

 private:
  std::size_t index(std::int64_t x, std::int64_t y) const { return static_cast<std::size_t>((y - y0_) * w_ + (x - x0_)); }
  std::int64_t x0_, y0_, w_, h_;
  std::vector<std::uint8_t> state_, near_, below_;
  std::vector<std::size_t> touched_, near_touched_, below_touched_;
};

// The two continuations of a sequence: the preferred one first. Steps by dx are preferred when
// dx == dy, so that a closed contour walked clockwise keeps to its outer border (000 §5.3.1).
struct Candidates {
  std::int64_t ax, ay, bx, by;
  Step a_step, b_step;
};
Candidates candidates(std::int64_t x, std::int64_t y, int dx, int dy) {
  if (dx == dy) return {x + dx, y, x, y + dy, Step::kX, Step::kY};
  return {x, y + dy, x + dx, y, Step::kY, Step::kX};
}

// The restart cell after a sequence ending at (x, y): the backward neighbour that is not the
// predecessor, and the direction that reaches it.
struct Restart {
  std::int64_t x, y;
  int dx, dy;
  Step last;
};
Restart restart_of(std::int64_t x, std::int64_t y, int dx, int dy, Step last) {
  if (last == Step::kY) return {x - dx, y, -dx, dy, Step::kX};
  return {x, y - dy, dx, -dy, Step::kY};
}

}  // namespace

std::string encode_positions(std::span<const CodedVoxel> voxels, const Box& box, std::vector<std::uint32_t>& order,
                             PositionStreams* streams) {
  order.clear();
  order.reserve(voxels.size());
  SymbolWriter position(std::vector<std::uint32_t>(kPositionFields, 0));
  SymbolWriter length(std::vector<std::uint32_t>(kLengthFields, 0));
  RunWriter step, control;
  SliceMap map(box);
  std::uint64_t chains = 0, sequences = 0;
  std::int64_t ref_x = box.x0, ref_y = box.y0;
  std::size_t begin = 0, previous_begin = 0;
  for (int z = box.z0; z <= box.z1; ++z) {
    std::size_t end = begin;
    while (end < voxels.size() && voxels[end].z == z) ++end;
    const std::span<const CodedVoxel> slice = voxels.subspan(begin, end - begin);
    map.begin_slice(z > box.z0 ? voxels.subspan(previous_begin, begin - previous_begin) : std::span<const CodedVoxel>());
    for (const CodedVoxel& v : slice) map.set(v.x, v.y, kPresent);
    const auto index_of = [&](std::int64_t x, std::int64_t y) {
      const auto it = std::lower_bound(slice.begin(), slice.end(), std::pair<std::int64_t, std::int64_t>(y, x),
                                       [](const CodedVoxel& v, const std::pair<std::int64_t, std::int64_t>& key) {
                                         return std::pair<std::int64_t, std::int64_t>(v.y, v.x) < key;
                                       });
      return static_cast<std::uint32_t>(begin + static_cast<std::size_t>(it - slice.begin()));
    };
    struct Start {
      std::int64_t x, y;
      std::uint32_t rank;  // 0: coded by coordinates
    };
    std::vector<Start> starts;
    std::int64_t from = -1;  // raster index of the previous start
    for (const CodedVoxel& s : slice) {
      if (map.get(s.x, s.y) != kPresent) continue;
      // The cells the scan passes are empty; the near ones count toward the start's rank.
      const std::int64_t target = map.raster(s.x, s.y);
      std::uint32_t rank = 0;
      for (std::int64_t r = from + 1; r < target; ++r)
        if (map.at(r) == kUnknown) {
          if (map.near(r)) ++rank;
          map.set_at(r, kAbsent);
        }
      starts.push_back({s.x, s.y, map.near(target) ? rank + 1 : 0});
      from = target;
      ++chains;
      std::int64_t x = s.x, y = s.y;
      int dx = 1, dy = 1;
      Step last = Step::kNone;
      map.done(x, y);
      order.push_back(index_of(x, y));
      bool first_sequence = true;
      while (true) {
        ++sequences;
        std::uint32_t steps = 0;
        Candidates c{};
        while (true) {
          c = candidates(x, y, dx, dy);
          const bool pa = map.possible(c.ax, c.ay), pb = map.possible(c.bx, c.by);
          if (map.available(c.ax, c.ay)) {
            if (pa && pb) step.bit(0);
            x = c.ax, y = c.ay, last = c.a_step;
          } else if (map.available(c.bx, c.by)) {
            if (pa && pb) {
              step.bit(1);
              map.set(c.ax, c.ay, kAbsent);
            }
            x = c.bx, y = c.by, last = c.b_step;
          } else {
            break;
          }
          map.done(x, y);
          order.push_back(index_of(x, y));
          ++steps;
        }
        length.integer(first_sequence ? kLengthFirst : kLengthRestart, steps);
        if (map.possible(c.ax, c.ay)) map.set(c.ax, c.ay, kAbsent);
        if (map.possible(c.bx, c.by)) map.set(c.bx, c.by, kAbsent);
        const Restart r = restart_of(x, y, dx, dy, last);
        if (!map.possible(r.x, r.y)) break;
        const bool again = map.available(r.x, r.y);
        control.bit(again ? 1u : 0u);
        if (!again) {
          map.set(r.x, r.y, kAbsent);
          break;
        }
        x = r.x, y = r.y, dx = r.dx, dy = r.dy, last = r.last;
        map.done(x, y);
        order.push_back(index_of(x, y));
        first_sequence = false;
      }
    }
    position.integer(kChains, static_cast<std::uint32_t>(starts.size()));
    for (std::size_t i = 0; i < starts.size(); ++i) {
      const Start& s = starts[i];
      position.integer(kNearRank, s.rank);
      if (s.rank == 0) {
        if (i == 0) {
          position.integer(kFirstX, zigzag(s.x - ref_x));
          position.integer(kFirstY, zigzag(s.y - ref_y));
        } else {
          const Start& p = starts[i - 1];
          position.integer(kNextDy, static_cast<std::uint32_t>(s.y - p.y));
          if (s.y == p.y) position.integer(kNextDxSameRow, static_cast<std::uint32_t>(s.x - p.x - 1));
          else position.integer(kNextDxNewRow, zigzag(s.x - p.x));
        }
      }
      if (i == 0) ref_x = s.x, ref_y = s.y;
    }
    previous_begin = begin;
    begin = end;
  }
  HVR_CHECK_EQ(begin, voxels.size());
  HVR_CHECK_EQ(order.size(), voxels.size());
  std::vector<std::string> parts{position.finish(), length.finish(), step.finish(), control.finish()};
  if (streams) {
    streams->position += parts[0].size();
    streams->length += parts[1].size();
    streams->step += parts[2].size();
    streams->control += parts[3].size();
    streams->chains += chains;
    streams->sequences += sequences;
  }
  return join(parts);
}

std::vector<CodedVoxel> decode_positions(std::string_view bytes, const Box& box, std::size_t count) {
  const std::vector<std::string_view> parts = split(bytes, 4);
  SymbolReader position(parts[0], std::vector<std::uint32_t>(kPositionFields, 0));
  SymbolReader length(parts[1], std::vector<std::uint32_t>(kLengthFields, 0));
  RunReader step(parts[2]), control(parts[3]);
  SliceMap map(box);
  std::vector<CodedVoxel> out;
  out.reserve(count);
  std::int64_t ref_x = box.x0, ref_y = box.y0;
  std::size_t slice_begin = 0, previous_begin = 0;
  for (int z = box.z0; z <= box.z1; ++z) {
    map.begin_slice(z > box.z0 ? std::span<const CodedVoxel>(out.data() + previous_begin, slice_begin - previous_begin)
                               : std::span<const CodedVoxel>());
    const auto take = [&](std::int64_t x, std::int64_t y) {
      if (out.size() >= count) corrupt("a position block holds more voxels than its header says");
      map.done(x, y);
      CodedVoxel v;
      v.x = static_cast<std::uint16_t>(x);
      v.y = static_cast<std::uint16_t>(y);
      v.z = static_cast<std::uint16_t>(z);
      out.push_back(v);
    };
    const std::uint32_t chains = position.integer(kChains);
    if (chains > count - out.size()) corrupt("a slice has more sequences than the block has voxels left");
    std::int64_t px = 0, py = 0, from = -1;
    for (std::uint32_t i = 0; i < chains; ++i) {
      std::int64_t x, y, target = -1;
      const std::uint32_t rank = position.integer(kNearRank);
      if (rank > 0) {
        std::uint32_t seen = 0;
        for (std::int64_t r = from + 1; r < map.cells(); ++r) {
          if (map.at(r) != kUnknown) continue;
          if (map.near(r) && ++seen == rank) {
            target = r;
            break;
          }
          map.set_at(r, kAbsent);
        }
        if (target < 0) corrupt("a sequence start's rank is beyond the slice");
        x = map.x_of(target), y = map.y_of(target);
      } else {
        if (i == 0) {
          x = ref_x + unzigzag(position.integer(kFirstX));
          y = ref_y + unzigzag(position.integer(kFirstY));
        } else {
          const std::uint32_t dy = position.integer(kNextDy);
          y = py + dy;
          x = dy == 0 ? px + 1 + position.integer(kNextDxSameRow) : px + unzigzag(position.integer(kNextDxNewRow));
        }
        if (!map.inside(x, y)) corrupt("a sequence starts outside the block's box");
        target = map.raster(x, y);
        if (target <= from) corrupt("a sequence starts before the previous one");
        for (std::int64_t r = from + 1; r < target; ++r)
          if (map.at(r) == kUnknown) map.set_at(r, kAbsent);
      }
      if (map.get(x, y) != kUnknown) corrupt("a sequence starts on a voxel already decoded or known empty");
      if (i == 0) ref_x = x, ref_y = y;
      px = x, py = y, from = target;
      int dx = 1, dy = 1;
      Step last = Step::kNone;
      take(x, y);
      bool first_sequence = true;
      while (true) {
        const std::uint32_t steps = length.integer(first_sequence ? kLengthFirst : kLengthRestart);
        if (steps > count - out.size()) corrupt("a sequence is longer than the block has voxels left");
        Candidates c{};
        for (std::uint32_t n = 0; n < steps; ++n) {
          c = candidates(x, y, dx, dy);
          const bool pa = map.possible(c.ax, c.ay), pb = map.possible(c.bx, c.by);
          bool to_a;
          if (pa && pb) {
            to_a = step.bit() == 0;
            if (!to_a) map.set(c.ax, c.ay, kAbsent);
          } else if (pa || pb) {
            to_a = pa;
          } else {
            corrupt("a sequence continues where no voxel can be");
          }
          if (to_a) x = c.ax, y = c.ay, last = c.a_step;
          else x = c.bx, y = c.by, last = c.b_step;
          take(x, y);
        }
        c = candidates(x, y, dx, dy);
        if (map.possible(c.ax, c.ay)) map.set(c.ax, c.ay, kAbsent);
        if (map.possible(c.bx, c.by)) map.set(c.bx, c.by, kAbsent);
        const Restart r = restart_of(x, y, dx, dy, last);
        if (!map.possible(r.x, r.y)) break;
        if (control.bit() == 0) {
          map.set(r.x, r.y, kAbsent);
          break;
        }
        x = r.x, y = r.y, dx = r.dx, dy = r.dy, last = r.last;
        take(x, y);
        first_sequence = false;
      }
    }
    previous_begin = slice_begin;
    slice_begin = out.size();
  }
  if (out.size() != count) corrupt("a position block holds fewer voxels than its header says");
  position.expect_end();
  length.expect_end();
  step.expect_end();
  control.expect_end();
  return out;
}

// ------------------------------------------------------------------------------------------------
// The other channels are coded in the positions' order, each voxel against a predictor voxel coded
// before it. The thesis takes the previous voxel of the stream; a voxel's neighbour in the slice
// before lies on the same surface one slice away, often closer in value and direction than the
// previous one in the stream, which at a chain start is far away. Each block keeps whichever of the
// two predictors codes it smaller (one byte in front says which).

std::vector<std::int32_t> spatial_predictors(std::span<const CodedVoxel> coded) {
  std::vector<std::pair<std::uint64_t, std::int32_t>> keys(coded.size());
  const auto key = [](std::int64_t x, std::int64_t y, std::int64_t z) {
    return (static_cast<std::uint64_t>(z) << 32) | (static_cast<std::uint64_t>(y) << 16) | static_cast<std::uint64_t>(x);
  };
  for (std::size_t i = 0; i < coded.size(); ++i) keys[i] = {key(coded[i].x, coded[i].y, coded[i].z), static_cast<std::int32_t>(i)};
  std::sort(keys.begin(), keys.end());
  const auto find = [&](std::int64_t x, std::int64_t y, std::int64_t z) -> std::int32_t {
    if (x < 0 || y < 0 || z < 0) return -1;
    const std::uint64_t k = key(x, y, z);
    const auto it = std::lower_bound(keys.begin(), keys.end(), std::pair<std::uint64_t, std::int32_t>(k, -1));
    return it != keys.end() && it->first == k ? it->second : -1;
  };
  std::vector<std::int32_t> out(coded.size(), -1);
  for (std::size_t i = 0; i < coded.size(); ++i) {
    const CodedVoxel& v = coded[i];
    const auto index = static_cast<std::int32_t>(i);
    // The voxel below (its slice is coded earlier), else the previous voxel when the sequence
    // reached this one from it, else a 4-neighbour coded earlier, else the previous voxel.
    std::int32_t p = find(v.x, v.y, static_cast<std::int64_t>(v.z) - 1);
    if (p < 0 && i > 0) {
      const CodedVoxel& q = coded[i - 1];
      if (q.z == v.z && std::abs(q.x - v.x) + std::abs(q.y - v.y) == 1) p = index - 1;
    }
    for (const auto& [dx, dy] : {std::pair{-1, 0}, std::pair{0, -1}, std::pair{1, 0}, std::pair{0, 1}}) {
      if (p >= 0) break;
      const std::int32_t n = find(v.x + dx, v.y + dy, v.z);
      if (n >= 0 && n < index) p = n;
    }
    if (p < 0) p = index - 1;
    out[i] = p;
  }
  return out;
}

namespace {

enum Predictor : std::uint8_t { kPrevious = 0, kSpatial = 1 };

std::vector<std::int32_t> previous_predictors(std::size_t n) {
  std::vector<std::int32_t> out(n);
  for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<std::int32_t>(i) - 1;
  return out;
}

// Codes with both predictors and keeps the one smaller as stored (the block is deflated when that
// helps); `code` maps (values, predictors) to bytes.
template <class T, class F>
std::string with_best_predictor(std::span<const T> values, std::span<const std::int32_t> spatial, F&& code) {
  const std::vector<std::int32_t> previous = previous_predictors(values.size());
  std::string a = code(values, std::span<const std::int32_t>(previous));
  std::string b = code(values, spatial);
  const auto stored = [](const std::string& s) { return std::min(s.size(), deflate(s).size()); };
  const bool spatial_wins = stored(b) < stored(a);
  return std::string(1, static_cast<char>(spatial_wins ? kSpatial : kPrevious)) + (spatial_wins ? b : a);
}

// The predictors a payload's first byte names.
std::vector<std::int32_t> predictors_for(std::string_view& bytes, std::span<const std::int32_t> spatial) {
  if (bytes.empty()) corrupt("a channel block is empty");
  const auto kind = static_cast<std::uint8_t>(bytes[0]);
  bytes.remove_prefix(1);
  if (kind == kPrevious) return previous_predictors(spatial.size());
  if (kind != kSpatial) corrupt("a channel block names an unknown predictor");
  return {spatial.begin(), spatial.end()};
}

// Gradient codes (000 §5.3.2): each of the code's two coordinates (6 bits each with 12-bit codes,
// 7 with 14) as the difference to the predictor's, modulo the coordinate's range. Two schemes: a
// small one for -1, 0, +1 and a large one for every difference, each with a symbol switching to the
// other. Both are Huffman codes fitted to the stream, and where to switch is chosen by dynamic
// programming over the two states (the paper switches by a look-ahead rule).

enum SmallSymbol : std::uint32_t { kSmallZero, kSmallMinus, kSmallPlus, kSmallSwitch, kSmallAlphabet };

struct Scheme {
  std::vector<int> small_cost, large_cost;  // bits per symbol; a symbol with no code costs kNoCode
};
constexpr int kNoCode = 20;

std::uint32_t small_symbol(int d) { return d == 0 ? kSmallZero : d < 0 ? kSmallMinus : kSmallPlus; }

// The mode path: switched[i] says a switch symbol precedes difference i, mode after it in large[i].
struct Path {
  std::vector<std::uint8_t> large, switched;
};

Path best_path(const std::vector<int>& d, const Scheme& s, int side) {
  const std::size_t n = d.size();
  constexpr std::int64_t kInf = std::numeric_limits<std::int64_t>::max() / 4;
  std::vector<std::uint8_t> from_other(2 * n);  // [i][state]: arrived by a switch
  std::int64_t cost_small = 0, cost_large = kInf;  // start in the small scheme
  const int small_switch = s.small_cost[kSmallSwitch], large_switch = s.large_cost[static_cast<std::size_t>(side)];
  for (std::size_t i = 0; i < n; ++i) {
    const bool small = d[i] >= -1 && d[i] <= 1;
    const std::int64_t in_small = small ? s.small_cost[small_symbol(d[i])] : kInf;
    const std::int64_t in_large = s.large_cost[zigzag(d[i])];
    const std::int64_t stay_small = cost_small + in_small, enter_small = cost_large + large_switch + in_small;
    const std::int64_t stay_large = cost_large + in_large, enter_large = cost_small + small_switch + in_large;
    from_other[2 * i] = enter_small < stay_small;
    from_other[2 * i + 1] = enter_large < stay_large;
    cost_small = std::min(std::min(stay_small, enter_small), kInf);
    cost_large = std::min(std::min(stay_large, enter_large), kInf);
  }
  Path p;
  p.large.assign(n, 0);
  p.switched.assign(n, 0);
  int state = cost_large < cost_small ? 1 : 0;
  for (std::size_t i = n; i-- > 0;) {
    p.large[i] = static_cast<std::uint8_t>(state);
    p.switched[i] = from_other[2 * i + static_cast<std::size_t>(state)];
    if (p.switched[i]) state ^= 1;
  }
  return p;
}

void count_path(const std::vector<int>& d, const Path& p, int side, std::vector<std::uint64_t>& small,
                std::vector<std::uint64_t>& large) {
  small.assign(kSmallAlphabet, 0);
  large.assign(static_cast<std::size_t>(side) + 1, 0);
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (p.switched[i]) ++(p.large[i] ? small[kSmallSwitch] : large[static_cast<std::size_t>(side)]);
    if (p.large[i]) ++large[zigzag(d[i])];
    else ++small[small_symbol(d[i])];
  }
}

std::vector<int> costs_of(const std::vector<std::uint64_t>& counts) {
  const Huffman h = Huffman::from_counts(counts);
  std::vector<int> out(counts.size());
  for (std::uint32_t s = 0; s < counts.size(); ++s) out[s] = h.has(s) ? h.length(s) : kNoCode;
  return out;
}

std::uint64_t path_bits(const std::vector<std::uint64_t>& small, const std::vector<std::uint64_t>& large) {
  const Huffman hs = Huffman::from_counts(small), hl = Huffman::from_counts(large);
  std::uint64_t bits = 0;
  for (std::uint32_t s = 0; s < small.size(); ++s) bits += small[s] * static_cast<std::uint64_t>(hs.length(s));
  for (std::uint32_t s = 0; s < large.size(); ++s) bits += large[s] * static_cast<std::uint64_t>(hl.length(s));
  return bits;
}

int wrap(int d, int side) {
  d = ((d % side) + side) % side;
  return d >= side / 2 ? d - side : d;
}

std::string code_gradients(std::span<const std::uint16_t> codes, std::span<const std::int32_t> predictors, int side) {
  std::array<std::vector<int>, 2> d;
  for (int k = 0; k < 2; ++k) {
    d[static_cast<std::size_t>(k)].resize(codes.size());
    for (std::size_t i = 0; i < codes.size(); ++i) {
      const int p = predictors[i] < 0 ? 0 : codes[static_cast<std::size_t>(predictors[i])];
      const int c = codes[i];
      d[static_cast<std::size_t>(k)][i] = k ? wrap(c / side - p / side, side) : wrap(c % side - p % side, side);
    }
  }
  std::array<Path, 2> paths;
  for (std::size_t k = 0; k < 2; ++k) {
    // Start from the paper's fixed small code (1, 2, 3 and 3 bits) and flat large costs, then refit
    // the codes to the chosen path and choose again, while that shrinks the stream.
    Scheme s{{1, 2, 3, 3}, std::vector<int>(static_cast<std::size_t>(side) + 1, width_of(static_cast<std::uint64_t>(side)))};
    std::uint64_t best = std::numeric_limits<std::uint64_t>::max();
    for (int round = 0; round < 4; ++round) {
      Path p = best_path(d[k], s, side);
      std::vector<std::uint64_t> small, large;
      count_path(d[k], p, side, small, large);
      const std::uint64_t bits = path_bits(small, large);
      if (bits >= best) break;
      best = bits;
      paths[k] = std::move(p);
      s.small_cost = costs_of(small);
      s.large_cost = costs_of(large);
    }
  }
  // Fields: small and large scheme of the low coordinate, then of the high one; per voxel the low
  // coordinate's symbols, then the high one's.
  SymbolWriter w({kSmallAlphabet, static_cast<std::uint32_t>(side) + 1, kSmallAlphabet, static_cast<std::uint32_t>(side) + 1});
  for (std::size_t i = 0; i < codes.size(); ++i)
    for (std::size_t k = 0; k < 2; ++k) {
      const Path& p = paths[k];
      const int di = d[k][i];
      const int small_field = 2 * static_cast<int>(k), large_field = small_field + 1;
      if (p.switched[i]) {
        if (p.large[i]) w.symbol(small_field, kSmallSwitch);
        else w.symbol(large_field, static_cast<std::uint32_t>(side));
      }
      if (p.large[i]) w.symbol(large_field, zigzag(di));
      else w.symbol(small_field, small_symbol(di));
    }
  return w.finish();
}

}  // namespace

std::string encode_gradients(std::span<const std::uint16_t> codes, std::span<const std::int32_t> predictors, int gradient_bits) {
  HVR_CHECK(gradient_bits == 12 || gradient_bits == 14);
  const int side = gradient_bits == 12 ? 64 : 128;
  return with_best_predictor(codes, predictors, [side](std::span<const std::uint16_t> c, std::span<const std::int32_t> p) {
    return code_gradients(c, p, side);
  });
}

std::vector<std::uint16_t> decode_gradients(std::string_view bytes, std::span<const std::int32_t> spatial, int gradient_bits) {
  HVR_CHECK(gradient_bits == 12 || gradient_bits == 14);
  const int side = gradient_bits == 12 ? 64 : 128;
  const std::vector<std::int32_t> predictors = predictors_for(bytes, spatial);
  SymbolReader r(bytes, {kSmallAlphabet, static_cast<std::uint32_t>(side) + 1, kSmallAlphabet, static_cast<std::uint32_t>(side) + 1});
  std::array<bool, 2> large{false, false};
  const std::size_t count = spatial.size();
  std::vector<std::uint16_t> out(count);
  for (std::size_t i = 0; i < count; ++i) {
    const int p = predictors[i] < 0 ? 0 : out[static_cast<std::size_t>(predictors[i])];
    std::array<int, 2> c{};
    for (int k = 0; k < 2; ++k) {
      bool& in_large = large[static_cast<std::size_t>(k)];
      int d = 0;
      for (int attempt = 0;; ++attempt) {
        if (in_large) {
          const std::uint32_t s = r.symbol(2 * k + 1);
          if (s != static_cast<std::uint32_t>(side)) {
            d = static_cast<int>(unzigzag(s));
            break;
          }
        } else {
          const std::uint32_t s = r.symbol(2 * k);
          if (s != kSmallSwitch) {
            d = s == kSmallZero ? 0 : s == kSmallMinus ? -1 : 1;
            break;
          }
        }
        if (attempt > 0) corrupt("a gradient stream switches schemes twice in a row");
        in_large = !in_large;
      }
      const int base = k ? p / side : p % side;
      c[static_cast<std::size_t>(k)] = ((base + d) % side + side) % side;
    }
    out[i] = static_cast<std::uint16_t>(c[1] * side + c[0]);
  }
  r.expect_end();
  return out;
}

// Values and magnitudes (000 §5.3.3): differences to the predictor's, Huffman coded (deflate over
// the block then takes the uniform runs).
std::string encode_values(std::span<const std::uint16_t> values, std::span<const std::int32_t> predictors) {
  return with_best_predictor(values, predictors, [](std::span<const std::uint16_t> v, std::span<const std::int32_t> p) {
    SymbolWriter w({0});
    for (std::size_t i = 0; i < v.size(); ++i) {
      const std::uint16_t base = p[i] < 0 ? 0 : v[static_cast<std::size_t>(p[i])];
      w.integer(0, zigzag(static_cast<std::int16_t>(static_cast<std::uint16_t>(v[i] - base))));
    }
    return w.finish();
  });
}

std::vector<std::uint16_t> decode_values(std::string_view bytes, std::span<const std::int32_t> spatial) {
  const std::vector<std::int32_t> p = predictors_for(bytes, spatial);
  SymbolReader r(bytes, {0});
  std::vector<std::uint16_t> out(spatial.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    const std::int64_t d = unzigzag(r.integer(0));
    if (d < -32768 || d > 32767) corrupt("a value difference is outside 16 bits");
    const std::uint16_t base = p[i] < 0 ? 0 : out[static_cast<std::size_t>(p[i])];
    out[i] = static_cast<std::uint16_t>(base + static_cast<std::uint16_t>(static_cast<std::int16_t>(d)));
  }
  r.expect_end();
  return out;
}

// Magnitudes bit for bit: the difference of the IEEE patterns (close positive floats have close
// patterns), modulo 2^32.
std::string encode_magnitudes(std::span<const float> magnitudes, std::span<const std::int32_t> predictors) {
  return with_best_predictor(magnitudes, predictors, [](std::span<const float> m, std::span<const std::int32_t> p) {
    SymbolWriter w({0});
    for (std::size_t i = 0; i < m.size(); ++i) {
      const std::uint32_t base = p[i] < 0 ? 0u : std::bit_cast<std::uint32_t>(m[static_cast<std::size_t>(p[i])]);
      w.integer(0, zigzag(static_cast<std::int32_t>(std::bit_cast<std::uint32_t>(m[i]) - base)));
    }
    return w.finish();
  });
}

std::vector<float> decode_magnitudes(std::string_view bytes, std::span<const std::int32_t> spatial) {
  const std::vector<std::int32_t> p = predictors_for(bytes, spatial);
  SymbolReader r(bytes, {0});
  std::vector<float> out(spatial.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    const std::uint32_t base = p[i] < 0 ? 0u : std::bit_cast<std::uint32_t>(out[static_cast<std::size_t>(p[i])]);
    out[i] = std::bit_cast<float>(base + static_cast<std::uint32_t>(unzigzag(r.integer(0))));
  }
  r.expect_end();
  return out;
}

// The occlusion bits: about a thousand distinct patterns per object, so a dictionary (most
// frequent first) and per voxel a Huffman-coded index, or 0 for the predictor's pattern.
std::string encode_hidden(std::span<const std::uint32_t> hidden, std::span<const std::int32_t> predictors) {
  std::vector<std::uint32_t> distinct(hidden.begin(), hidden.end());
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  const auto index_of = [&](std::uint32_t v) {
    return static_cast<std::uint32_t>(std::lower_bound(distinct.begin(), distinct.end(), v) - distinct.begin());
  };
  std::vector<std::uint64_t> counts(distinct.size(), 0);
  for (const std::uint32_t h : hidden) ++counts[index_of(h)];
  std::vector<std::uint32_t> rank(distinct.size());
  for (std::uint32_t i = 0; i < rank.size(); ++i) rank[i] = i;
  std::stable_sort(rank.begin(), rank.end(), [&](std::uint32_t a, std::uint32_t b) { return counts[a] > counts[b]; });
  std::vector<std::uint32_t> symbol(distinct.size());
  std::string dictionary;
  put_u32(dictionary, static_cast<std::uint32_t>(distinct.size()));
  for (std::uint32_t i = 0; i < rank.size(); ++i) {
    symbol[rank[i]] = i + 1;
    put_u32(dictionary, distinct[rank[i]]);
  }
  const auto alphabet = static_cast<std::uint32_t>(distinct.size()) + 1;
  return with_best_predictor(hidden, predictors, [&](std::span<const std::uint32_t> h, std::span<const std::int32_t> p) {
    SymbolWriter w({alphabet});
    for (std::size_t i = 0; i < h.size(); ++i)
      w.symbol(0, p[i] >= 0 && h[static_cast<std::size_t>(p[i])] == h[i] ? 0 : symbol[index_of(h[i])]);
    return dictionary + w.finish();
  });
}

std::vector<std::uint32_t> decode_hidden(std::string_view bytes, std::span<const std::int32_t> spatial) {
  const std::vector<std::int32_t> p = predictors_for(bytes, spatial);
  const std::size_t count = spatial.size();
  if (bytes.size() < 4) corrupt("an occlusion block is shorter than its dictionary size");
  const std::uint32_t n = get_u32(bytes, 0);
  if (n > count || n > (bytes.size() - 4) / 4) corrupt("an occlusion block's dictionary does not fit the block");
  std::vector<std::uint32_t> dictionary(n);
  for (std::uint32_t i = 0; i < n; ++i) dictionary[i] = get_u32(bytes, 4 + 4 * static_cast<std::size_t>(i));
  SymbolReader r(bytes.substr(4 + 4 * static_cast<std::size_t>(n)), {n + 1});
  std::vector<std::uint32_t> out(count);
  for (std::size_t i = 0; i < count; ++i) {
    const std::uint32_t s = r.symbol(0);
    if (s == 0) {
      if (p[i] < 0) corrupt("an occlusion block repeats the predictor of a voxel that has none");
      out[i] = out[static_cast<std::size_t>(p[i])];
    } else {
      out[i] = dictionary[s - 1];
    }
  }
  r.expect_end();
  return out;
}

std::string deflate(std::string_view raw) {
  uLongf size = compressBound(static_cast<uLong>(raw.size()));
  std::string out(size, '\0');
  const int status = compress2(reinterpret_cast<Bytef*>(out.data()), &size, reinterpret_cast<const Bytef*>(raw.data()),
                               static_cast<uLong>(raw.size()), 9);
  if (status != Z_OK) throw RuntimeError("zlib: compress2 failed (" + std::to_string(status) + ")");
  out.resize(size);
  return out;
}

std::string inflate(std::string_view stored, std::size_t raw_size) {
  check_memory(raw_size, "hvrl: an inflated block");
  std::string out(raw_size, '\0');
  uLongf size = static_cast<uLongf>(raw_size);
  uLong consumed = static_cast<uLong>(stored.size());
  // A zero-length output buffer needs a valid pointer for zlib.
  Bytef empty = 0;
  const int status = uncompress2(raw_size ? reinterpret_cast<Bytef*>(out.data()) : &empty, &size,
                                 reinterpret_cast<const Bytef*>(stored.data()), &consumed);
  if (status != Z_OK || size != raw_size || consumed != stored.size())
    corrupt("a deflated block does not inflate to its stated size");
  return out;
}

}  // namespace hvr::voxellist::codec
