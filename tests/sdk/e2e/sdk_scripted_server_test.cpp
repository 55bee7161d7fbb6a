// The Subscription against a scripted Stream server (no posecastd): it follows the ack / layout
// / frame protocol, and recovers from a packet that fails to decode by re-sending its settings,
// which the server answers with a full key frame.
#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>

#include <atomic>
#include <condition_variable>
#include <mutex>

#include "posecast/client/client.h"
#include "posecast/v1/stream.grpc.pb.h"
#include "sdk/sdk_test_support.h"

namespace posecast::client {
namespace {

namespace pb = ::posecast::v1;

class ScriptedStream final : public pb::Stream::Service {
 public:
  grpc::Status Subscribe(grpc::ServerContext*,
                         grpc::ServerReaderWriter<pb::SubscribeResponse, pb::SubscribeRequest>* stream) override {
    const codec::CodecRig rig = testing::fox_like_rig();
    const auto layout = testing::layout_of(rig, Format::kLocal);
    testing::ServerUnit unit(rig, layout, 9);
    pb::SubscribeRequest req;
    if (!stream->Read(&req)) return grpc::Status::OK;
    record(req);
    pb::SubscribeResponse m;
    pb::SubscribeAck* ack = m.mutable_ack();
    ack->set_sequence(req.sequence());
    ack->set_tick_hz(30);
    ack->set_tick_divisor(1);
    ack->set_tick(1);
    stream->Write(m);
    m.Clear();
    pb::StreamLayout* l = m.mutable_layout();
    l->set_rig_id(0);
    l->set_rig_name("fox");
    l->set_format(pb::POSE_FORMAT_LOCAL);
    const std::vector<std::uint8_t> blob = codec::serialize_layout(*layout);
    l->set_layout(std::string(blob.begin(), blob.end()));
    stream->Write(m);
    auto frame = [&](std::uint64_t tick, bool corrupt, bool full_key) {
      unit.step(tick, 1.0f / 30);
      std::string bytes(unit.packet().begin(), unit.packet().end());
      if (corrupt) bytes.push_back('\xff');
      pb::SubscribeResponse f;
      f.mutable_frame()->set_tick(tick);
      f.mutable_frame()->set_full_key(full_key);
      f.mutable_frame()->set_interest_sequence(last_sequence_);
      pb::UnitPacket* p = f.mutable_frame()->add_units();
      p->set_unit_id(5);
      p->set_rig_id(0);
      p->set_packet(bytes);
      p->set_key(unit.key());
      stream->Write(f);
    };
    frame(1, false, true);
    frame(2, true, false);  // a delta the client cannot decode
    // The client's resync: the same settings again. Answer with a full key frame.
    if (!stream->Read(&req)) return grpc::Status::OK;
    record(req);
    m.Clear();
    m.mutable_ack()->set_sequence(req.sequence());
    m.mutable_ack()->set_tick_hz(30);
    m.mutable_ack()->set_tick_divisor(1);
    stream->Write(m);
    unit.encoder().force_key();
    frame(3, false, true);
    while (stream->Read(&req)) record(req);  // until the client cancels
    return grpc::Status::OK;
  }

  void record(const pb::SubscribeRequest& r) {
    std::lock_guard lock(mutex_);
    requests_.push_back(r);
    last_sequence_ = r.sequence();
  }
  std::vector<pb::SubscribeRequest> requests() {
    std::lock_guard lock(mutex_);
    return requests_;
  }

 private:
  std::mutex mutex_;
  std::vector<pb::SubscribeRequest> requests_;
  std::uint64_t last_sequence_ = 0;
};

TEST(SdkScriptedServer, ADecodeFailureIsRecoveredByAFullKeyFrame) {
  ScriptedStream service;
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  ASSERT_TRUE(server);
  ASSERT_GT(port, 0);

  std::unique_ptr<Client> client;
  ASSERT_TRUE(Client::connect(ClientOptions{"127.0.0.1:" + std::to_string(port)}, client).ok());
  SubscribeOptions o;
  o.settings.format = Format::kLocal;
  o.settings.interest = Interest::units({5});
  o.settings.rate_hz = 15;
  o.fetch_rig_metadata = false;  // the script has no Control service
  std::unique_ptr<Subscription> sub;
  const Status s = client->subscribe(o, sub);
  ASSERT_TRUE(s.ok()) << s.message;
  ASSERT_TRUE(sub->wait_for_frame(3, std::chrono::milliseconds(5000)));
  const SubscriptionStats st = sub->stats();
  EXPECT_EQ(st.frames, 3u);
  EXPECT_EQ(st.packets, 2u);
  EXPECT_EQ(st.packets_failed, 1u);
  EXPECT_NE(st.last_error.find("unit 5"), std::string::npos) << st.last_error;
  EXPECT_EQ(st.resyncs, 1u);
  EXPECT_TRUE(sub->poses().contains(5)) << "back with the full key frame";
  EXPECT_EQ(sub->poses().latest_tick(), 3u);
  sub->close();
  const std::vector<pb::SubscribeRequest> reqs = service.requests();
  ASSERT_EQ(reqs.size(), 2u);
  EXPECT_EQ(reqs[0].sequence(), 1u);
  EXPECT_EQ(reqs[1].sequence(), 2u);
  EXPECT_EQ(reqs[1].format(), pb::POSE_FORMAT_LOCAL);
  ASSERT_EQ(reqs[1].interest().unit_ids_size(), 1);
  EXPECT_EQ(reqs[1].interest().unit_ids(0), 5u);
  EXPECT_FLOAT_EQ(reqs[1].rate_hz(), 15.0f);
  server->Shutdown();
}

}  // namespace
}  // namespace posecast::client
