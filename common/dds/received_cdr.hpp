// A received sample as Cyclone keeps it, serialised (its serdata), for readers that read the CDR
// in place instead of having Cyclone deserialise it (the learner's inbox). Apart from dds.hpp so
// that Cyclone's ddsi headers reach only the code that reads serialised samples.
#pragma once

#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>

#include <bit>
#include <cstddef>
#include <cstdint>
#include <span>

namespace activesense::dds {

// Takes up to n samples as Cyclone holds them (see ReceivedCdr), with no deserialisation; returns
// how many (or a negative DDS error code), and info says which of them hold valid data.
inline int take_cdr(dds_entity_t reader, ddsi_serdata** out, dds_sample_info_t* info, int n) {
  return dds_takecdr(reader, out, static_cast<uint32_t>(n), info, 0);
}

// A received sample in the serialised form Cyclone keeps it in (take_cdr): a reference to
// its serdata and a view of its bytes, released by reset(). Whoever holds one must keep the
// sample's type alive until then (freeing a small serdata returns it to its type's pool).
class ReceivedCdr {
 public:
  ReceivedCdr() = default;
  ReceivedCdr(const ReceivedCdr&) = delete;
  ReceivedCdr& operator=(const ReceivedCdr&) = delete;
  ~ReceivedCdr() { reset(); }
  // Takes over the reference d (one dds_takecdr returned); nullptr holds nothing.
  void adopt(ddsi_serdata* d) {
    reset();
    if (d == nullptr) return;
    d_ = d;
    ref_ = ddsi_serdata_to_ser_ref(d, 0, ddsi_serdata_size(d), &bytes_);
  }
  void reset() {
    if (ref_ != nullptr) ddsi_serdata_to_ser_unref(ref_, &bytes_);
    if (d_ != nullptr) ddsi_serdata_unref(d_);
    d_ = ref_ = nullptr;
    bytes_ = {};
  }
  // The data after the 4-byte encapsulation header when it is XCDR1 in this machine's byte
  // order (Cyclone byte-swaps a received sample to the native order); empty otherwise.
  std::span<const unsigned char> native_xcdr1() const {
    const auto* b = static_cast<const unsigned char*>(bytes_.iov_base);
    const std::size_t n = bytes_.iov_len;
    // The header: encoding 0x0000 (CDR, big-endian) or 0x0001 (little-endian), two option bytes.
    const unsigned char native = std::endian::native == std::endian::little ? 1 : 0;
    if (b == nullptr || n < 4 || b[0] != 0 || b[1] != native) return {};
    return {b + 4, n - 4};
  }
  // Deserialises into a sample of the type (Cyclone's own way, reusing its buffers).
  bool to_sample(void* sample) const {
    return d_ != nullptr && ddsi_serdata_to_sample(d_, sample, nullptr, nullptr);
  }
  const ddsi_serdata* get() const { return d_; }
  // The serialised form, header included (empty when nothing is held).
  std::span<const unsigned char> bytes() const {
    return {static_cast<const unsigned char*>(bytes_.iov_base), bytes_.iov_len};
  }

 private:
  ddsi_serdata* d_ = nullptr;
  ddsi_serdata* ref_ = nullptr;  // to_ser_ref's, for bytes_
  ddsrt_iovec_t bytes_{};
};

}  // namespace activesense::dds
