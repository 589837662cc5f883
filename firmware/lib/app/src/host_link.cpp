#include "host_link.hpp"

#include <string.h>

#include "board_common.hpp"

namespace aha {
namespace app {

HostLink::HostLink(HostSink& sink)
    : sink_(sink),
      decoder_(proto::Receiver::kBoard),
      counters_(),
      tick_(0),
      seq_(0),
      last_rx_seq_(0),
      rx_seq_known_(false) {
  memset(tx_, 0, sizeof tx_);
}

void HostLink::receive(const uint8_t* data, size_t len, Handler& handler) {
  if (data == nullptr) return;
  for (size_t i = 0; i < len; ++i) {
    switch (decoder_.push(data[i])) {
      case proto::FrameDecoder::Result::kMessage:
        note_accepted(decoder_.header());
        handler.on_message(decoder_.header(), decoder_.message());
        break;
      case proto::FrameDecoder::Result::kRejected:
        note_rejected(decoder_.rejection().code);
        handler.on_rejected(decoder_.rejection());
        break;
      case proto::FrameDecoder::Result::kNone:
        break;
    }
  }
}

void HostLink::note_accepted(const proto::Header& h) {
  count_up(counters_.frames_ok);
  count_up(counters_.rejected.frames_ok);
  // Only a verified header: the sequence of a rejected frame may be garbage. A HELLO
  // opens a host's session, whose numbering starts where that host likes.
  const bool hello = h.msg_id == static_cast<uint8_t>(proto::MsgId::kHello);
  if (rx_seq_known_ && !hello && h.seq != static_cast<uint16_t>(last_rx_seq_ + 1u)) {
    count_up(counters_.seq_gaps);
  }
  last_rx_seq_ = h.seq;
  rx_seq_known_ = true;
}

void HostLink::note_rejected(proto::ErrorCode code) {
  using proto::ErrorCode;
  count_up(counters_.frames_rejected);
  proto::Counters& r = counters_.rejected;
  switch (code) {
    case ErrorCode::kCrcMismatch: return count_up(r.crc_mismatch);
    case ErrorCode::kFrameOverrun: return count_up(r.frame_overrun);
    case ErrorCode::kBadCobs: return count_up(r.bad_cobs);
    case ErrorCode::kShortFrame: return count_up(r.short_frame);
    case ErrorCode::kBadVersion: return count_up(r.bad_version);
    case ErrorCode::kUnknownMessage: return count_up(r.unknown_message);
    case ErrorCode::kWrongDirection: return count_up(r.wrong_direction);
    case ErrorCode::kBadLength: return count_up(r.bad_length);
    default: return count_up(r.bad_value);
  }
}

void HostLink::ack(const proto::Header& h) {
  proto::Ack a;
  a.ref_seq = h.seq;
  a.ref_id = h.msg_id;
  send(a);
}

void HostLink::error(const proto::Header& h, proto::ErrorCode code, uint8_t field, uint8_t index) {
  count_up(counters_.commands_refused);
  proto::Error e;
  e.ref_seq = h.seq;
  e.ref_id = h.msg_id;
  e.code = code;
  e.field = field;
  e.index = index;
  send(e);
}

void HostLink::log(proto::LogLevel level, const Text& text) {
  proto::Log l;
  l.level = level;
  l.tick = tick_;
  copy_text(l.text, sizeof l.text, text.c_str());
  send(l);
}

void HostLink::finish(size_t n) {
  if (n == 0) {
    count_up(counters_.frames_dropped);  // cannot happen for messages built here; counted anyway
    return;
  }
  seq_ = static_cast<uint16_t>(seq_ + 1u);
  if (sink_.write(tx_, n)) {
    count_up(counters_.frames_sent);
  } else {
    count_up(counters_.frames_dropped);
  }
}

}  // namespace app
}  // namespace aha
