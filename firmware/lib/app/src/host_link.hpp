// The board's host link: decodes incoming frames for a Handler, and frames every message
// the board sends. Each send encodes a message object the caller owns into the link's
// frame buffer in one call, so a LOG raised while another message is being built cannot
// overwrite it.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "app_interfaces.hpp"
#include "app_text.hpp"
#include "proto.hpp"

namespace aha {
namespace app {

class HostLink {
 public:
  // Receives what the decoder produced.
  class Handler {
   public:
    virtual void on_message(const proto::Header& h, const proto::Message& m) = 0;
    virtual void on_rejected(const proto::Rejection& r) = 0;

   protected:
    ~Handler() = default;
  };

  // Every counter saturates at 0xFFFFFFFF (a host sending garbage at full speed would
  // wrap a decoder's 32-bit counter within a day).
  struct Counters {
    uint32_t frames_ok;        // frames decoded and validated
    uint32_t frames_rejected;  // frames refused by the decoder
    uint32_t commands_refused; // valid frames refused by the board (ERROR 32+)
    uint32_t frames_sent;
    uint32_t frames_dropped;   // the HostSink refused them
    uint32_t seq_gaps;         // accepted frames (HELLO aside) whose seq is not the previous one's + 1
    proto::Counters rejected;  // frames_ok and the rejections by reason, as the decoder's
  };

  explicit HostLink(HostSink& sink);

  void receive(const uint8_t* data, size_t len, Handler& handler);

  template <class M>
  void send(const M& msg) {
    finish(proto::encode_frame(msg, seq_, tx_, sizeof tx_));
  }
  void ack(const proto::Header& h);
  // A refused command: counted in commands_refused.
  void error(const proto::Header& h, proto::ErrorCode code, uint8_t field = proto::kNoField,
             uint8_t index = proto::kNoField);
  void log(proto::LogLevel level, const Text& text);

  // LOG lines carry the tick they were raised in.
  void set_tick(uint32_t tick) { tick_ = tick; }
  const Counters& counters() const { return counters_; }
  const proto::Counters& decoder_counters() const { return decoder_.counters(); }

 private:
  void finish(size_t n);
  void note_accepted(const proto::Header& h);
  void note_rejected(proto::ErrorCode code);

  HostSink& sink_;
  proto::FrameDecoder decoder_;
  Counters counters_;
  uint32_t tick_;
  uint16_t seq_;
  uint16_t last_rx_seq_;
  bool rx_seq_known_;
  uint8_t tx_[proto::kMaxWireBytes];
};

}  // namespace app
}  // namespace aha
