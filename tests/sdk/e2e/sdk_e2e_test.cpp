// End to end on loopback: posecastd in-process (posecast_service), the Fox rig, a few units;
// the SDK connects, checks the rig, subscribes in MODEL, LOCAL and MATRIX and compares what it
// decoded with QueryPose (the server's exact poses of that tick); interest changes on the same
// stream; a root change shows in the frame of the tick the server named.
#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>

#include <cmath>
#include <thread>

#include "posecast/client/client.h"
#include "posecast/v1/control.grpc.pb.h"
#include "service/server.h"

namespace posecast::client {
namespace {

namespace pb = ::posecast::v1;
using std::chrono::milliseconds;

constexpr double kTickHz = 30.0;
constexpr float kSpacing = 1000.0f;  // units apart along x (the Fox is in centimetres)

class SdkEndToEnd : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    service::ServiceOptions o;
    o.listen = "127.0.0.1:0";
    o.tick_hz = kTickHz;
    o.threads = 1;
    std::string error;
    server_ = service::Server::start(o, error).release();
    ASSERT_NE(server_, nullptr) << error;
    ASSERT_TRUE(Client::connect(ClientOptions{server_->address()}, client_).ok());
    control_ = pb::Control::NewStub(client_->channel()).release();

    pb::LoadRigRequest load;
    load.set_path(std::string(POSECAST_SOURCE_DIR) + "/assets/fox/rig.json");
    load.set_metres_per_unit(0.01f);
    pb::LoadRigResponse loaded;
    grpc::ClientContext c1;
    const grpc::Status s1 = control_->LoadRig(&c1, load, &loaded);
    ASSERT_TRUE(s1.ok()) << s1.error_message();
    ASSERT_EQ(loaded.rigs_size(), 1);
    rig_name_ = new std::string(loaded.rigs(0).name());

    pb::CreateUnitsRequest create;
    for (int i = 0; i < 3; ++i) {
      pb::UnitSpec* spec = create.add_units();
      spec->mutable_rig()->set_name(*rig_name_);
      spec->mutable_root()->mutable_translation()->set_x(kSpacing * static_cast<float>(i));
      pb::ParameterAssignment* p = spec->add_parameters();
      p->set_name("speed");
      p->set_float_value(0.4f * static_cast<float>(i + 1));
    }
    pb::CreateUnitsResponse created;
    grpc::ClientContext c2;
    const grpc::Status s2 = control_->CreateUnits(&c2, create, &created);
    ASSERT_TRUE(s2.ok()) << s2.error_message();
    units_ = new std::vector<UnitId>(created.unit_ids().begin(), created.unit_ids().end());
  }
  static void TearDownTestSuite() {
    delete control_;
    control_ = nullptr;
    client_.reset();
    if (server_) server_->shutdown();
    delete server_;
    server_ = nullptr;
    delete units_;
    units_ = nullptr;
    delete rig_name_;
    rig_name_ = nullptr;
  }

  static std::unique_ptr<Subscription> subscribe(Format format, Interest interest) {
    SubscribeOptions o;
    o.settings.format = format;
    o.settings.interest = std::move(interest);
    std::unique_ptr<Subscription> sub;
    const Status s = client_->subscribe(o, sub);
    EXPECT_TRUE(s.ok()) << s.message;
    return sub;
  }

  static Interest ids(std::vector<UnitId> v) { return Interest::units(std::move(v)); }

  // The server's exact pose of `unit` at `tick`.
  static pb::UnitPose query(UnitId unit, std::uint64_t tick) {
    pb::QueryPoseRequest req;
    req.add_unit_ids(unit);
    req.set_tick(tick);
    req.set_skinning(true);
    pb::QueryPoseResponse resp;
    grpc::ClientContext c;
    const grpc::Status s = control_->QueryPose(&c, req, &resp);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return resp.units_size() == 1 ? resp.units(0) : pb::UnitPose{};
  }

  static std::vector<UnitId> stream_units(const Subscription& sub) {
    std::vector<UnitId> out;
    sub.poses().units(out);
    return out;
  }

  static service::Server* server_;
  static std::unique_ptr<Client> client_;
  static pb::Control::Stub* control_;
  static std::vector<UnitId>* units_;
  static std::string* rig_name_;
};

service::Server* SdkEndToEnd::server_ = nullptr;
std::unique_ptr<Client> SdkEndToEnd::client_;
pb::Control::Stub* SdkEndToEnd::control_ = nullptr;
std::vector<UnitId>* SdkEndToEnd::units_ = nullptr;
std::string* SdkEndToEnd::rig_name_ = nullptr;

TEST_F(SdkEndToEnd, RigMetadataChecksTheMesh) {
  std::vector<RigSummary> rigs;
  ASSERT_TRUE(client_->list_rigs(rigs).ok());
  ASSERT_EQ(rigs.size(), 1u);
  RigInfo rig;
  Status s = client_->get_rig(*rig_name_, rig);
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_EQ(rig.joint_count(), rigs[0].joint_count);
  EXPECT_EQ(rig.joint_count(), 24u);
  EXPECT_FLOAT_EQ(rig.metres_per_unit, 0.01f);
  RigInfo by_id;
  ASSERT_TRUE(client_->get_rig(rigs[0].id, by_id).ok());
  EXPECT_EQ(by_id.joint_names, rig.joint_names);
  // The Fox mesh's own skin (joint names and inverse binds as glTF gives them) matches.
  MeshMatch match;
  s = match_mesh(rig, rig.joint_names, rig.inverse_bind, 1e-5f, match);
  EXPECT_TRUE(s.ok()) << s.message;
  EXPECT_FALSE(client_->get_rig("no-such-rig", rig).ok());
}

class SdkEndToEndFormats : public SdkEndToEnd, public ::testing::WithParamInterface<Format> {};

TEST_P(SdkEndToEndFormats, DecodedPosesEqualTheServersPosesWithinTheBudget) {
  const Format format = GetParam();
  auto sub = subscribe(format, ids(*units_));
  ASSERT_TRUE(sub);
  ASSERT_TRUE(sub->wait_for_frame(0, milliseconds(3000)));
  ASSERT_TRUE(sub->wait_for_frame(sub->poses().latest_tick() + 5, milliseconds(3000))) << "frames keep coming";
  EXPECT_EQ(stream_units(*sub), *units_);
  EXPECT_DOUBLE_EQ(sub->stats().tick_hz, kTickHz);
  const RigInfo* rig = sub->poses().rig(0).get();
  ASSERT_NE(rig, nullptr) << "the subscription fetched the rig's metadata";
  const std::size_t n = rig->joint_count();
  double worst_mm = 0;
  for (UnitId u : *units_) {
    std::vector<Trs> model(format == Format::kMatrix ? 0 : n);
    std::vector<Mat34> skin(n);
    std::uint64_t tick = 0;
    ASSERT_TRUE(sub->poses().latest(u, PoseOut{model, {}, skin}, &tick).ok());
    const pb::UnitPose want = query(u, tick);
    ASSERT_EQ(want.model_size(), static_cast<int>(12 * n));
    ASSERT_EQ(want.skinning_size(), static_cast<int>(12 * n));
    for (std::size_t j = 0; j < n; ++j) {
      Mat34 m, sk;
      for (int k = 0; k < 12; ++k) {
        m.m[k] = want.model(static_cast<int>(12 * j) + k);
        sk.m[k] = want.skinning(static_cast<int>(12 * j) + k);
      }
      if (format == Format::kMatrix) {
        for (int k = 0; k < 12; ++k) ASSERT_EQ(skin[j].m[k], sk.m[k]) << "MATRIX is exact: unit " << u << " joint " << j;
        continue;
      }
      const float distance = rig->parents[j] == codec::kNoParent ? 100.0f : 3.0f;  // cm: ACL's virtual vertices
      worst_mm = std::max(worst_mm, codec::vertex_error_mm(m, codec::to_mat34(model[j]), distance, rig->metres_per_unit));
    }
  }
  EXPECT_LE(worst_mm, 1.0) << "max error (budget: 1 mm)";
  RecordProperty("max_error_mm", std::to_string(worst_mm));
  const SubscriptionStats st = sub->stats();
  EXPECT_EQ(st.packets_failed, 0u) << st.last_error;
  EXPECT_GT(st.bytes, 0u);
}

INSTANTIATE_TEST_SUITE_P(All, SdkEndToEndFormats, ::testing::Values(Format::kModel, Format::kLocal, Format::kMatrix),
                         [](const auto& p) { return std::string(codec::format_name(p.param)); });

TEST_F(SdkEndToEnd, InterestChangesOnTheSameStreamTakeEffect) {
  const std::vector<UnitId>& u = *units_;
  auto sub = subscribe(Format::kLocal, ids({u[0]}));
  ASSERT_TRUE(sub);
  ASSERT_TRUE(sub->wait_for_frame(0, milliseconds(3000)));
  EXPECT_EQ(stream_units(*sub), std::vector<UnitId>{u[0]});

  std::uint64_t seq = 0;
  ASSERT_TRUE(sub->set_interest(ids({u[1], u[2]}), &seq).ok());
  Status s = sub->wait_for_ack(seq, milliseconds(3000));
  ASSERT_TRUE(s.ok()) << s.message;
  ASSERT_TRUE(sub->wait_for_frame(0, milliseconds(3000), seq));
  EXPECT_EQ(stream_units(*sub), (std::vector<UnitId>{u[1], u[2]}));

  // A sphere around the third unit's root.
  ASSERT_TRUE(sub->set_interest(Interest::sphere(2 * kSpacing, 0, 0, 100.0f), &seq).ok());
  ASSERT_TRUE(sub->wait_for_ack(seq, milliseconds(3000)).ok());
  ASSERT_TRUE(sub->wait_for_frame(0, milliseconds(3000), seq));
  EXPECT_EQ(stream_units(*sub), std::vector<UnitId>{u[2]});
  Mat34 root;
  ASSERT_TRUE(sub->poses().sample_root(u[2], sub->render_time(), root));
  EXPECT_NEAR(root.m[3], 2 * kSpacing, 1e-2);

  // An unknown unit: the request is refused, the stream and its settings stay.
  ASSERT_TRUE(sub->set_interest(ids({u[0], 999999}), &seq).ok());
  s = sub->wait_for_ack(seq, milliseconds(3000));
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message.find("999999"), std::string::npos) << s.message;
  ASSERT_TRUE(sub->wait_for_frame(sub->poses().latest_tick() + 2, milliseconds(3000)));
  EXPECT_TRUE(sub->active());
  EXPECT_EQ(stream_units(*sub), std::vector<UnitId>{u[2]});
  EXPECT_EQ(sub->stats().packets_failed, 0u) << sub->stats().last_error;
}

TEST_F(SdkEndToEnd, AFormatChangeSwitchesLayoutsOnTheSameStream) {
  const UnitId unit = (*units_)[0];
  auto sub = subscribe(Format::kModel, ids({unit}));
  ASSERT_TRUE(sub);
  ASSERT_TRUE(sub->wait_for_frame(0, milliseconds(3000)));
  StreamSettings matrix = sub->settings();
  matrix.format = Format::kMatrix;
  std::uint64_t seq = 0;
  ASSERT_TRUE(sub->update(matrix, &seq).ok());
  ASSERT_TRUE(sub->wait_for_ack(seq, milliseconds(3000)).ok());
  ASSERT_TRUE(sub->wait_for_frame(0, milliseconds(3000), seq));
  const std::size_t n = sub->poses().joint_count(unit);
  ASSERT_EQ(n, 24u);
  std::vector<Mat34> skin(n);
  std::vector<Trs> model(n);
  std::uint64_t tick = 0;
  EXPECT_FALSE(sub->poses().latest(unit, PoseOut{model, {}, {}}, &tick).ok()) << "MATRIX frames have no TRS";
  ASSERT_TRUE(sub->poses().latest(unit, PoseOut{{}, {}, skin}, &tick).ok());
  const pb::UnitPose want = query(unit, tick);
  ASSERT_EQ(want.skinning_size(), static_cast<int>(12 * n));
  for (std::size_t j = 0; j < n; ++j)
    for (int k = 0; k < 12; ++k) ASSERT_EQ(skin[j].m[k], want.skinning(static_cast<int>(12 * j) + k)) << j;
  EXPECT_EQ(sub->stats().packets_failed, 0u) << sub->stats().last_error;
}

TEST_F(SdkEndToEnd, ARootChangeShowsInTheFrameOfTheTickTheServerNamed) {
  const UnitId unit = (*units_)[1];
  auto sub = subscribe(Format::kModel, ids({unit}));
  ASSERT_TRUE(sub);
  ASSERT_TRUE(sub->wait_for_frame(0, milliseconds(3000)));
  pb::SetRootTransformsRequest req;
  pb::UnitRootTransform* r = req.add_roots();
  r->set_unit_id(unit);
  r->mutable_root()->mutable_translation()->set_x(kSpacing + 250.0f);
  r->mutable_root()->mutable_translation()->set_z(-75.0f);
  pb::SetRootTransformsResponse resp;
  grpc::ClientContext c;
  ASSERT_TRUE(control_->SetRootTransforms(&c, req, &resp).ok());
  const std::uint64_t tick = resp.tick();
  ASSERT_TRUE(sub->wait_for_frame(tick, milliseconds(3000)));
  const double ts = sub->tick_seconds();
  Mat34 before, after;
  ASSERT_TRUE(sub->poses().sample_root(unit, static_cast<double>(tick - 1) * ts, before));
  ASSERT_TRUE(sub->poses().sample_root(unit, static_cast<double>(tick) * ts, after));
  EXPECT_NEAR(before.m[3], kSpacing, 1e-2) << "tick " << tick - 1 << " still has the old root";
  EXPECT_NEAR(after.m[3], kSpacing + 250.0f, 1e-2) << "tick " << tick << " has the new root";
  EXPECT_NEAR(after.m[11], -75.0f, 1e-2);
}

TEST_F(SdkEndToEnd, ClosingEndsTheStreamAndKeepsThePoses) {
  auto sub = subscribe(Format::kMatrix, ids({(*units_)[0]}));
  ASSERT_TRUE(sub);
  ASSERT_TRUE(sub->wait_for_frame(0, milliseconds(3000)));
  sub->close();
  EXPECT_FALSE(sub->active());
  EXPECT_TRUE(sub->status().ok()) << sub->status().message;
  EXPECT_TRUE(sub->poses().contains((*units_)[0]));
  EXPECT_FALSE(sub->set_interest(ids({(*units_)[1]})).ok());
  // A first request the server refuses comes back from subscribe().
  SubscribeOptions bad;
  bad.settings.interest = ids({424242});
  std::unique_ptr<Subscription> none;
  const Status s = client_->subscribe(bad, none);
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(none, nullptr);
}

}  // namespace
}  // namespace posecast::client
