// The external method's worker protocol as calibench reads it (methods/external/PROTOCOL.md):
// a worker's handshake line and its reply to a trial. Both must end in a reading (a refused
// reply is an Estimate with ok = false or a protocol violation) or calibench's errors.
#include "calibench/external/protocol.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calibench;
  const std::string line(reinterpret_cast<const char*>(data), size);
  fuzz::expect_result_or_calibench_error([&] { external::parse_handshake(line); });
  fuzz::expect_result_or_calibench_error([&] {
    const external::Reply r = external::parse_reply(line, 7);
    if (!r.protocol_violation && r.estimate.ok && !r.estimate.T_est.matrix().allFinite()) {
      std::fprintf(stderr, "fuzz: an accepted reply with a non-finite T_est\n");
      std::abort();
    }
    external::excerpt(line);
  });
  return 0;
}
