// codec.hpp: the signal stage. A scheme turns the channels of a recording (one per marker and axis) into
// independently decodable segments, and back. The container stores segments without looking inside them.
// No HDF5 here: the container depends on this header, never the other way round (ARCHITECTURE.md).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <future>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "mocarc/error.hpp"
#include "mocarc/recording.hpp"

namespace mocarc {

// What the encoder must guarantee on every valid sample of every channel, after decoding.
enum class TargetKind {
  max_abs_error,   // |decoded - original| <= value, in the channel's units (the caller converts from mm)
  max_error_rate,  // the study's eq. 2 per channel: mean over valid samples of |f' - f| / |f| <= value
};
struct Target {
  TargetKind kind = TargetKind::max_abs_error;
  double value = 0.5;
};

// The study's coefficient orders.
enum class Selection { power, frequency };

// The channels of a recording as the codec sees them: channel c is marker c / 3, axis c % 3.
struct ChannelSet {
  std::size_t n_frames = 0;
  std::size_t n_channels = 0;
  std::vector<double> x;             // x[c * n_frames + f]; gaps may hold anything (NaN)
  std::vector<std::uint8_t> valid;   // valid[c * n_frames + f]: 1 = present; gaps are never counted in errors
  double rate_hz = 0.0;
  double value(std::size_t c, std::size_t f) const { return x[c * n_frames + f]; }
  bool is_valid(std::size_t c, std::size_t f) const { return valid[c * n_frames + f] != 0; }
};

struct EncodeOptions {
  Target target;
  std::size_t window = 1024;        // study scheme: FFT window length; others may use it as a block hint
  std::size_t overlap = 0;          // study scheme: frames shared by consecutive windows (< window)
  Selection select = Selection::frequency;
  unsigned threads = 1;             // worker threads for encoding (channels are independent)
  // true: the encoder measures its errors by decoding its bytes with the scheme's decoder (decode_all).
  // false (mocarc-dct): on its own reconstruction, which runs the decoder's arithmetic (spec §7) on the
  // coefficients and corrections it codes, without parsing the bytes back; for callers that decode the stored
  // bytes themselves afterwards and check the bound there (pack decodes the file it wrote, as unpack does).
  bool check_by_decoding = true;
  // true: EncodedSet::decoded holds the decoded values (a recording-sized array). false: it stays empty and
  // EncodedSet::decoded_channel_sums holds what the container needs of them (pack: 5 MB less for choreonet/14).
  bool keep_decoded = true;
};

using ParamValue = std::variant<std::int64_t, double, std::string>;
using Params = std::vector<std::pair<std::string, ParamValue>>;

// How the segments of an encoded set are laid out; everything a decoder needs besides the segment bytes.
struct EncodedLayout {
  std::string scheme;               // e.g. "study-fft", "mocarc-dct"
  Params params;                    // scheme parameters, stored as attributes of the codec group
  std::size_t n_frames = 0;
  std::size_t n_channels = 0;
  std::size_t block_frames = 0;     // segment (c, b) covers frames [b * block_frames, (b+1) * block_frames)
  std::size_t n_blocks = 0;
};

struct EncodedSet {
  EncodedLayout layout;
  std::vector<std::vector<std::uint8_t>> segments;  // segments[c * n_blocks + b]
  std::vector<double> max_abs_error;                // per channel, measured with decode() (0 if no valid sample)
  std::vector<double> error_rate;                   // per channel, study eq. 2, measured with decode()
  std::uint64_t coefficients_kept = 0;              // the study's count of kept coefficients
  // Coefficients are counted as the study does: a complex coefficient counts as one.
  // What the scheme's own decode() gave for these segments when the encoder checked them, channel-major
  // [c * n_frames + f]; empty if the encoder kept none. The container computes its decoded-content digest
  // from it instead of decoding a second time.
  std::vector<double> decoded;
  // Without keep_decoded: per channel c, the sum over its valid frames f of decoded_sum_weight(3 f + c % 3) times
  // the decoded value (the channel's part of spec/FORMAT.md §8.2's marker sums, summed block after block).
  std::vector<double> decoded_channel_sums;
};

// spec/FORMAT.md §8.2: the weight of coordinate k = 3 f + a in the decoded-content sums, in [1, 2).
inline double decoded_sum_weight(std::uint64_t k) { return 1.0 + static_cast<double>((k * 40503u) % 65536u) / 65536.0; }

// Fetches the bytes of segment (channel, block); the container reads only what is asked for. A scheme may ask
// for segments of channels outside the request (mocarc-dct: the references of predicted segments).
using SegmentFetcher = std::function<Result<std::vector<std::uint8_t>>(std::size_t channel, std::size_t block)>;

struct DecodeRequest {
  std::vector<std::size_t> channels;  // which channels, in the order wanted in `out`
  std::size_t frame_begin = 0;
  std::size_t frame_end = 0;          // exclusive
};

class Scheme {
 public:
  virtual ~Scheme() = default;
  virtual std::string_view name() const = 0;
  // Encodes every channel so that `options.target` holds after decode(). Fails (ErrorKind::input) if it cannot.
  virtual Result<EncodedSet> encode(const ChannelSet& channels, const EncodeOptions& options) const = 0;
  // Blocks [first, last] whose segments are needed to decode frames [frame_begin, frame_end).
  virtual std::pair<std::size_t, std::size_t> blocks_needed(const EncodedLayout& layout, std::size_t frame_begin,
                                                            std::size_t frame_end) const = 0;
  // Decodes the request into out[i * (frame_end - frame_begin) + (f - frame_begin)] for the i-th channel asked.
  // Damaged segments give ErrorKind::verification; it never reads outside a segment.
  virtual Status decode(const EncodedLayout& layout, const SegmentFetcher& fetch, const DecodeRequest& request,
                        std::span<double> out) const = 0;
};

// The scheme registered under `name`, or nullptr.
const Scheme* find_scheme(std::string_view name);
// Names of all schemes, the default first.
std::vector<std::string> scheme_names();
inline constexpr std::string_view kDefaultScheme = "mocarc-dct";
inline constexpr std::string_view kStudyScheme = "study-fft";

// Decodes every channel of an in-memory encoded set (used by the encoders to measure what they made), on
// `threads` threads.
Result<std::vector<double>> decode_all(const Scheme& scheme, const EncodedSet& set, unsigned threads = 1);
// The same into the caller's buffer (channel-major, n_channels * n_frames values; a smaller one is a usage error):
// no allocation, and no zero-filling of values the decoder writes anyway.
Status decode_all(const Scheme& scheme, const EncodedSet& set, std::span<double> out, unsigned threads = 1);

// scheme.decode(layout, fetch, req, out) split over `threads` threads: the request is cut into parts of one
// axis (channel % 3, the channels a mocarc-dct reference can come from) and one block each, decoded
// independently into disjoint parts of `out`. `fetch` must then be safe to call from several threads at once.
// With one thread it is that one call.
// The values are those of one scheme.decode call (each part is decoded by the same code); on failure, the
// error of the first failed part (in request order) is returned.
Status decode_parallel(const Scheme& scheme, const EncodedLayout& layout, const SegmentFetcher& fetch,
                       const DecodeRequest& req, std::span<double> out, unsigned threads);
// Receives part of a request's decoded values: the channels at positions index[j] of req.channels, frames
// [f0, f1), as values[j * (f1 - f0) + (f - f0)]. Called from several threads at once, for disjoint parts.
using DecodeSink = std::function<void(std::span<const std::size_t> index, std::size_t f0, std::size_t f1,
                                      std::span<const double> values)>;
// The same decode, each (axis, block) part handed to `sink` as it is decoded: no buffer of the whole request
// (unpack writes the values straight into the recording's frame-major array).
Status decode_parallel(const Scheme& scheme, const EncodedLayout& layout, const SegmentFetcher& fetch,
                       const DecodeRequest& req, const DecodeSink& sink, unsigned threads);

// Start-up costs paid once per process, moved to a background thread so that they overlap reading the input:
// FFTW's planner (its first plan about 3 ms, each further length 1-3 ms) and OpenSSL's SHA-256 (about 2.5 ms on
// first use). Plans the mocarc-dct transforms of a recording of n_frames (0: not known yet, plans a full block
// only) in blocks of block_frames (0: the encoder's) in the directions asked for. Changes no result. The
// future's destructor waits for the work.
std::future<void> warm_up_async(std::size_t n_frames, std::size_t block_frames, bool forward, bool inverse);

// Error of `decoded` against `channels` on valid samples: per-channel max |d - x| and study eq. 2 rate.
struct ChannelErrors {
  std::vector<double> max_abs_error;
  std::vector<double> error_rate;
};
ChannelErrors measure_errors(const ChannelSet& channels, std::span<const double> decoded);

// The codec's channel view of a recording, converting nothing (units stay the recording's).
ChannelSet channels_from_recording(const Recording& rec);
// Writes decoded channels (all of them, in order, frames [0, n_frames)) back into rec.xyz at valid samples;
// gaps stay NaN.
void store_channels(Recording& rec, std::span<const double> decoded);

// Helpers to read scheme parameters; absent or mistyped ones give ErrorKind::verification naming the key.
Result<std::int64_t> param_int(const Params& params, std::string_view key);
Result<double> param_double(const Params& params, std::string_view key);
Result<std::string> param_string(const Params& params, std::string_view key);

}  // namespace mocarc
