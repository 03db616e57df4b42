// cuda-emu's warp shuffles and votes on top of the scheduler's warp collectives (scheduler.cpp): each lane's value
// goes in, and when every lane of the mask has arrived each gets what CUDA defines (lanes outside the mask read
// nothing: a lane reading one is a fault, its value being undefined on the device).
#include <string>

#include "pixood_cuda_emu.h"

namespace pixood::emu {

const char* collective_name(Collective c) {
  switch (c) {
    case Collective::ShflIdx: return "__shfl_sync";
    case Collective::ShflUp: return "__shfl_up_sync";
    case Collective::ShflDown: return "__shfl_down_sync";
    case Collective::ShflXor: return "__shfl_xor_sync";
    case Collective::Ballot: return "__ballot_sync";
    case Collective::Any: return "__any_sync";
    case Collective::All: return "__all_sync";
    case Collective::SyncWarp: return "__syncwarp";
    case Collective::WmmaLoad: return "wmma::load_matrix_sync";
    case Collective::WmmaStore: return "wmma::store_matrix_sync";
    case Collective::WmmaMma: return "wmma::mma_sync";
  }
  return "a warp collective";
}

namespace {

struct ShuffleSlot {
  uint64_t in = 0, out = 0;
  int arg = 0;
};

struct ShuffleKey {
  Collective kind;
  int width;
};

void shuffle_complete(void* const* payloads, unsigned mask, void* context) {
  const auto& key = *static_cast<const ShuffleKey*>(context);
  const int width = key.width;
  for (int lane = 0; lane < 32; ++lane) {
    if (!(mask & (1u << lane))) continue;
    auto& me = *static_cast<ShuffleSlot*>(payloads[lane]);
    const int base = lane / width * width, pos = lane % width;
    int src = lane;
    switch (key.kind) {
      case Collective::ShflIdx: src = base + ((me.arg % width) + width) % width; break;
      case Collective::ShflUp: src = pos >= me.arg ? lane - me.arg : lane; break;
      case Collective::ShflDown: src = pos + me.arg < width ? lane + me.arg : lane; break;
      default: {
        const int x = lane ^ me.arg;
        src = (x >= 0 && x < base + width && x < 32) ? x : lane;
      }
    }
    if (!(mask & (1u << src)))
      fault(std::string(collective_name(key.kind)) + ": lane " + std::to_string(lane) + " reads lane " +
            std::to_string(src) + ", which is not in the mask (its value is undefined on the device)");
    me.out = static_cast<ShuffleSlot*>(payloads[src])->in;
  }
}

struct VoteSlot {
  int predicate = 0;
  unsigned out = 0;
};

void vote_complete(void* const* payloads, unsigned mask, void* context) {
  const Collective kind = *static_cast<const Collective*>(context);
  unsigned ballot = 0;
  for (int lane = 0; lane < 32; ++lane)
    if ((mask & (1u << lane)) && static_cast<VoteSlot*>(payloads[lane])->predicate) ballot |= 1u << lane;
  const unsigned v = kind == Collective::Ballot ? ballot : kind == Collective::Any ? (ballot != 0) : (ballot == mask);
  for (int lane = 0; lane < 32; ++lane)
    if (mask & (1u << lane)) static_cast<VoteSlot*>(payloads[lane])->out = v;
}

}  // namespace

uint64_t shuffle(Collective kind, unsigned mask, uint64_t bits, int arg, int width, std::source_location where) {
  if (width < 1 || width > 32 || (width & (width - 1)) != 0)
    fault(std::string(collective_name(kind)) + ": width " + std::to_string(width) + " is not a power of two up to 32");
  ShuffleSlot slot{bits, 0, arg};
  ShuffleKey key{kind, width};
  warp_collective(kind, mask, &slot, &key, sizeof key, &shuffle_complete, &key, where);
  return slot.out;
}

unsigned vote(Collective kind, unsigned mask, int predicate, std::source_location where) {
  VoteSlot slot{predicate, 0};
  warp_collective(kind, mask, &slot, nullptr, 0, &vote_complete, &kind, where);
  return slot.out;
}

}  // namespace pixood::emu
