// An independent ROS 2 parameter client on eProsima Fast DDS (the DDS under ROS 2's
// default RMW, rmw_fastrtps), for the interop tests. It does what rmw_fastrtps does for
// `ros2 param get/set` (rmw_request.cpp, rmw_response.cpp):
//
//  - topics rq/<node>/<service>Request and rr/<node>/<service>Reply, types
//    rcl_interfaces::srv::dds_::<Service>_Request_ / _Response_, QoS reliable, volatile,
//    keep last 10 (rmw_qos_profile_services_default);
//  - waits until the request writer and the reply reader are both matched (as
//    rmw_service_server_is_available does);
//  - sends each request with related_sample_identity = (its reply reader's GUID,
//    sequence number UNKNOWN), and remembers the sequence number the writer gave it;
//  - takes a reply as its own only when the reply's related_sample_identity names its
//    reply reader or request writer and carries that sequence number (rclcpp matches
//    pending requests by sequence number). Replies that fail this are counted, not used.
//
// Usage:
//   fastdds_peer params NODE NAME VALUE BAD_VALUE
//     gets the double parameter NAME of node NODE (e.g. /arena_estimator), sets it to
//     VALUE, gets it again, then tries BAD_VALUE, and prints one JSON object:
//     {"first": .., "set_ok": .., "after": .., "bad_ok": .., "bad_reason": "..",
//      "unmatched_replies": N, "errors": [..]}
//   fastdds_peer observe SECONDS READY_FILE [graph]
//     (with graph: discovery only, the arena-state reader best effort and never read, so a
//     second observer beside the first costs the graph next to nothing)
//     subscribes to rt/arena/state as rclcpp's default QoS does (reliable, volatile, keep
//     last 10), decodes each sample (types from shepherd_msgs.idl), and records the topic,
//     reliability and durability of every writer and reader that discovery announces;
//     writes READY_FILE once its reader exists, stops after SECONDS or once the writers of
//     the arena state are gone, and prints {"arena_states": N (distinct stamps),
//     "repeated_states": N (a stamp again, as a lockstep re-send publishes it), "max_robots": .., "frame_ids":
//     [..], "last_stamp": .., "endpoints": [{"kind", "topic", "reliable",
//     "transient_local"}, ..], "errors": [..]}.
//   fastdds_peer clock START_S SECONDS RATE_HZ
//     publishes rosgraph_msgs/msg/Clock on rt/clock best effort, volatile, keep last 1 (as
//     rclcpp's ClockQoS, `ros2 bag play --clock`), from START_S advancing in real time, at
//     RATE_HZ for SECONDS, and prints {"published": N, "first_s": .., "last_s": .., "errors": []}.
// Exit status 0 when every step worked, 1 otherwise. ROS_DOMAIN_ID picks the domain.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <mutex>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastrtps/rtps/common/WriteParams.h>

#include <fastdds/dds/domain/DomainParticipantListener.hpp>

#include "rcl_interfaces.h"
#include "rcl_interfacesPubSubTypes.h"
#include "shepherd_msgs.h"
#include "shepherd_msgsPubSubTypes.h"

using namespace eprosima::fastdds::dds;
using eprosima::fastrtps::rtps::GUID_t;
using eprosima::fastrtps::rtps::SequenceNumber_t;
using eprosima::fastrtps::rtps::WriteParams;
namespace msg = rcl_interfaces::msg::dds_;
namespace srv = rcl_interfaces::srv::dds_;

namespace {

std::vector<std::string> errors;
int unmatched_replies = 0;

std::string json_string(const std::string& s) {
    std::ostringstream o;
    o << '"';
    for (char c : s) {
        if (c == '"' || c == '\\') o << '\\' << c;
        else if (static_cast<unsigned char>(c) < 0x20) o << "\\u00" << "0123456789abcdef"[(c >> 4) & 0xf] << "0123456789abcdef"[c & 0xf];
        else o << c;
    }
    return o.str() + '"';
}

std::string json_number(double v, bool ok) {
    if (!ok) return "null";
    std::ostringstream o;
    o.precision(17);
    o << v;
    return o.str();
}

// A keep-last endpoint QoS (DataReaderQos or DataWriterQos) with the given reliability and
// durability.
template <class Q>
Q keep_last(Q q, bool reliable, bool transient_local, int depth) {
    q.reliability().kind = reliable ? RELIABLE_RELIABILITY_QOS : BEST_EFFORT_RELIABILITY_QOS;
    q.durability().kind = transient_local ? TRANSIENT_LOCAL_DURABILITY_QOS : VOLATILE_DURABILITY_QOS;
    q.history().kind = KEEP_LAST_HISTORY_QOS;
    q.history().depth = depth;
    return q;
}

// One service's client endpoints, as rmw_fastrtps creates them for a client.
template <class ReqT, class RespT>
class ServiceClient {
public:
    ServiceClient(DomainParticipant* p, const std::string& node, const std::string& service, TypeSupport req_type, TypeSupport resp_type) {
        std::string base = node.substr(node.find_first_not_of('/'));
        req_type.register_type(p);
        resp_type.register_type(p);
        req_topic_ = p->create_topic("rq/" + base + "/" + service + "Request", req_type.get_type_name(), TOPIC_QOS_DEFAULT);
        resp_topic_ = p->create_topic("rr/" + base + "/" + service + "Reply", resp_type.get_type_name(), TOPIC_QOS_DEFAULT);
        DataWriterQos wq = keep_last(DATAWRITER_QOS_DEFAULT, true, false, 10);
        DataReaderQos rq = keep_last(DATAREADER_QOS_DEFAULT, true, false, 10);
        // rmw_fastrtps creates the reply reader before the request writer.
        reader_ = p->create_subscriber(SUBSCRIBER_QOS_DEFAULT)->create_datareader(resp_topic_, rq);
        writer_ = p->create_publisher(PUBLISHER_QOS_DEFAULT)->create_datawriter(req_topic_, wq);
        name_ = service;
    }

    // As rmw_service_server_is_available: both halves matched.
    bool wait_available(std::chrono::seconds limit) {
        auto end = std::chrono::steady_clock::now() + limit;
        while (std::chrono::steady_clock::now() < end) {
            PublicationMatchedStatus w;
            SubscriptionMatchedStatus r;
            writer_->get_publication_matched_status(w);
            reader_->get_subscription_matched_status(r);
            if (w.current_count > 0 && r.current_count > 0) return true;
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
        errors.push_back(name_ + ": the service never became available");
        return false;
    }

    // Sends `req` as rmw_send_request does and waits for the reply that answers it.
    bool call(ReqT& req, RespT& resp, std::chrono::seconds limit) {
        WriteParams wparams;
        wparams.related_sample_identity().writer_guid() = reader_->guid();
        if (!writer_->write(&req, wparams)) {
            errors.push_back(name_ + ": the request could not be written");
            return false;
        }
        SequenceNumber_t sent = wparams.sample_identity().sequence_number();
        auto end = std::chrono::steady_clock::now() + limit;
        while (std::chrono::steady_clock::now() < end) {
            if (!reader_->wait_for_unread_message(eprosima::fastrtps::Duration_t(0, 100000000))) continue;
            RespT got;
            SampleInfo info;
            while (reader_->take_next_sample(&got, &info) == ReturnCode_t::RETCODE_OK) {
                if (!info.valid_data) continue;
                const auto& rel = info.related_sample_identity;
                bool ours = rel.writer_guid() == reader_->guid() || rel.writer_guid() == writer_->guid();
                if (ours && rel.sequence_number() == sent) {
                    resp = got;
                    return true;
                }
                unmatched_replies++;
            }
        }
        errors.push_back(name_ + ": no reply answered the request within the time limit");
        return false;
    }

private:
    Topic* req_topic_ = nullptr;
    Topic* resp_topic_ = nullptr;
    DataReader* reader_ = nullptr;
    DataWriter* writer_ = nullptr;
    std::string name_;
};

// rcl_interfaces/msg/ParameterType
constexpr uint8_t PARAMETER_DOUBLE = 3;

bool get_double(ServiceClient<srv::GetParameters_Request_, srv::GetParameters_Response_>& get, const std::string& name, double& out) {
    srv::GetParameters_Request_ req;
    req.names_({name});
    srv::GetParameters_Response_ resp;
    if (!get.call(req, resp, std::chrono::seconds(5))) return false;
    if (resp.values_().size() != 1) {
        errors.push_back("get_parameters: " + std::to_string(resp.values_().size()) + " values for 1 name");
        return false;
    }
    const auto& v = resp.values_()[0];
    if (v.type_() != PARAMETER_DOUBLE) {
        errors.push_back("get_parameters: " + name + " has type " + std::to_string(v.type_()) + ", not double");
        return false;
    }
    out = v.double_value_();
    return true;
}

bool set_double(ServiceClient<srv::SetParameters_Request_, srv::SetParameters_Response_>& set, const std::string& name, double value, bool& ok, std::string& reason) {
    msg::Parameter_ p;
    p.name_(name);
    p.value_().type_(PARAMETER_DOUBLE);
    p.value_().double_value_(value);
    srv::SetParameters_Request_ req;
    req.parameters_({p});
    srv::SetParameters_Response_ resp;
    if (!set.call(req, resp, std::chrono::seconds(5))) return false;
    if (resp.results_().size() != 1) {
        errors.push_back("set_parameters: " + std::to_string(resp.results_().size()) + " results for 1 parameter");
        return false;
    }
    ok = resp.results_()[0].successful_();
    reason = resp.results_()[0].reason_();
    return true;
}

// A participant as rmw_fastrtps creates one, on ROS_DOMAIN_ID; null (after printing the
// error report) when it cannot be created.
DomainParticipant* participant(DomainParticipantListener* listener) {
    const char* domain_env = std::getenv("ROS_DOMAIN_ID");
    DomainId_t domain = domain_env ? static_cast<DomainId_t>(std::atoi(domain_env)) : 0;
    DomainParticipantQos pq = PARTICIPANT_QOS_DEFAULT;
    pq.name("fastdds_peer");
    // rmw_fastrtps puts the security enclave in the participant's user data.
    std::string enclave = "enclave=/;";
    pq.user_data().data_vec(std::vector<eprosima::fastrtps::rtps::octet>(enclave.begin(), enclave.end()));
    DomainParticipant* p = DomainParticipantFactory::get_instance()->create_participant(domain, pq, listener, StatusMask::none());
    if (p == nullptr) std::cout << "{\"errors\": [\"cannot create a Fast DDS participant\"]}" << std::endl;
    return p;
}

void finish(DomainParticipant* p) {
    p->delete_contained_entities();
    DomainParticipantFactory::get_instance()->delete_participant(p);
}

std::string errors_json() {
    std::ostringstream out;
    out << "[";
    for (size_t i = 0; i < errors.size(); ++i) out << (i ? ", " : "") << json_string(errors[i]);
    out << "]";
    return out.str();
}

int params(const std::string& node, const std::string& name, double value, double bad) {
    DomainParticipant* p = participant(nullptr);
    if (p == nullptr) return 1;
    ServiceClient<srv::GetParameters_Request_, srv::GetParameters_Response_> get(p, node, "get_parameters", TypeSupport(new srv::GetParameters_Request_PubSubType()), TypeSupport(new srv::GetParameters_Response_PubSubType()));
    ServiceClient<srv::SetParameters_Request_, srv::SetParameters_Response_> set(p, node, "set_parameters", TypeSupport(new srv::SetParameters_Request_PubSubType()), TypeSupport(new srv::SetParameters_Response_PubSubType()));
    double first = 0, after = 0;
    bool set_ok = false, bad_ok = true;
    std::string set_reason, bad_reason;
    bool have_first = false, have_set = false, have_after = false, have_bad = false;
    if (get.wait_available(std::chrono::seconds(20)) && set.wait_available(std::chrono::seconds(20))) {
        have_first = get_double(get, name, first);
        have_set = set_double(set, name, value, set_ok, set_reason);
        have_after = get_double(get, name, after);
        have_bad = set_double(set, name, bad, bad_ok, bad_reason);
    }
    std::ostringstream out;
    out << "{\"first\": " << json_number(first, have_first)
        << ", \"set_ok\": " << (have_set ? (set_ok ? "true" : "false") : "null")
        << ", \"set_reason\": " << json_string(set_reason)
        << ", \"after\": " << json_number(after, have_after)
        << ", \"bad_ok\": " << (have_bad ? (bad_ok ? "true" : "false") : "null")
        << ", \"bad_reason\": " << json_string(bad_reason)
        << ", \"unmatched_replies\": " << unmatched_replies << ", \"errors\": " << errors_json() << "}";
    std::cout << out.str() << std::endl;
    finish(p);
    return errors.empty() ? 0 : 1;
}

// What discovery announced about one remote endpoint.
struct Endpoint {
    std::string kind, topic, guid;
    bool reliable, transient_local;
};

// A GUID as 32 hex digits (prefix, then entity id): how a Gid's 16 bytes read.
std::string hex_guid(const eprosima::fastrtps::rtps::GUID_t& g) {
    std::ostringstream o;
    o << std::hex;
    for (auto b : g.guidPrefix.value) o << (b < 16 ? "0" : "") << static_cast<int>(b);
    for (auto b : g.entityId.value) o << (b < 16 ? "0" : "") << static_cast<int>(b);
    return o.str();
}

template <class Bytes>
std::string hex_bytes(const Bytes& data) {
    std::ostringstream o;
    o << std::hex;
    for (auto b : data) o << (b < 16 ? "0" : "") << static_cast<int>(b);
    return o.str();
}

// Records every remote writer and reader that discovery reports.
class Discovery : public DomainParticipantListener {
public:
    void on_publisher_discovery(DomainParticipant*, eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
        if (info.status != eprosima::fastrtps::rtps::WriterDiscoveryInfo::DISCOVERED_WRITER) return;
        const auto& q = info.info.m_qos;
        add({"writer", info.info.topicName().to_string(), hex_guid(info.info.guid()), q.m_reliability.kind == RELIABLE_RELIABILITY_QOS, q.m_durability.kind == TRANSIENT_LOCAL_DURABILITY_QOS});
    }
    void on_subscriber_discovery(DomainParticipant*, eprosima::fastrtps::rtps::ReaderDiscoveryInfo&& info) override {
        if (info.status != eprosima::fastrtps::rtps::ReaderDiscoveryInfo::DISCOVERED_READER) return;
        const auto& q = info.info.m_qos;
        add({"reader", info.info.topicName().to_string(), hex_guid(info.info.guid()), q.m_reliability.kind == RELIABLE_RELIABILITY_QOS, q.m_durability.kind == TRANSIENT_LOCAL_DURABILITY_QOS});
    }
    std::vector<Endpoint> endpoints() {
        std::lock_guard<std::mutex> g(mutex_);
        return seen_;
    }

private:
    void add(Endpoint e) {
        std::lock_guard<std::mutex> g(mutex_);
        seen_.push_back(std::move(e));
    }
    std::mutex mutex_;
    std::vector<Endpoint> seen_;
};

bool finite(double v) { return std::isfinite(v); }

int observe(double seconds, const std::string& ready, bool graph_only) {
    namespace sm = shepherd_msgs::msg::dds_;
    Discovery discovery;
    DomainParticipant* p = participant(&discovery);
    if (p == nullptr) return 1;
    // Discovery callbacks only: the data reader is polled.
    p->set_listener(&discovery, StatusMask::none());
    TypeSupport type(new sm::ArenaState_PubSubType());
    type.register_type(p);
    Topic* topic = p->create_topic("rt/arena/state", type.get_type_name(), TOPIC_QOS_DEFAULT);
    // graph: only discovery is read; the arena-state reader (best effort, keep last 1) only
    // tells when the estimator has gone, and costs the graph next to nothing.
    DataReaderQos rq = graph_only ? keep_last(DATAREADER_QOS_DEFAULT, false, false, 1) : keep_last(DATAREADER_QOS_DEFAULT, true, false, 10);
    DataReader* reader = p->create_subscriber(SUBSCRIBER_QOS_DEFAULT)->create_datareader(topic, rq);
    // ros_discovery_info as rmw reads it: reliable, transient local; the latest sample of
    // each participant is what the graph holds.
    namespace rdc = rmw_dds_common::msg::dds_;
    TypeSupport info_type(new rdc::ParticipantEntitiesInfo_PubSubType());
    info_type.register_type(p);
    Topic* info_topic = p->create_topic("ros_discovery_info", info_type.get_type_name(), TOPIC_QOS_DEFAULT);
    DataReaderQos iq = keep_last(DATAREADER_QOS_DEFAULT, true, true, 100);
    DataReader* info_reader = p->create_subscriber(SUBSCRIBER_QOS_DEFAULT)->create_datareader(info_topic, iq);
    // participant gid -> node fq name -> (readers, writers), from its latest announcement;
    // ros_discovery_info is keyless, so every participant's announcements are samples of one
    // instance: keep many.
    std::map<std::string, std::map<std::string, std::pair<std::vector<std::string>, std::vector<std::string>>>> graph;
    auto take_infos = [&]() {
        rdc::ParticipantEntitiesInfo_ pi;
        SampleInfo si;
        ReturnCode_t rc;
        while ((rc = info_reader->take_next_sample(&pi, &si)) == ReturnCode_t::RETCODE_OK) {
            if (!si.valid_data) continue;
            // Every endpoint a node has announced during the run is its own: a node that
            // tears down re-announces as it drops its endpoints one by one, and the graph
            // seen while it ran is what the test looks at, so announcements add up.
            auto& nodes = graph[hex_bytes(pi.participant_gid_().data_())];
            auto add = [](std::vector<std::string>& v, const std::string& g) {
                if (std::find(v.begin(), v.end(), g) == v.end()) v.push_back(g);
            };
            for (const auto& n : pi.node_entities_info_seq_()) {
                std::string ns = n.node_namespace_().to_string();
                std::string fq = (ns == "/" ? std::string() : ns) + "/" + n.node_name_().to_string();
                auto& e = nodes[fq];
                for (const auto& g : n.reader_gid_seq_()) add(e.first, hex_bytes(g.data_()));
                for (const auto& g : n.writer_gid_seq_()) add(e.second, hex_bytes(g.data_()));
            }
        }
    };
    if (!ready.empty()) std::ofstream(ready) << "ready";
    long states = 0, repeated = 0;
    size_t max_robots = 0;
    double last_stamp = -1.0, first_stamp = -1.0, max_gap = 0.0, max_gap_at = -1.0;
    std::vector<std::string> frames;
    bool was_matched = false;
    auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<long>(seconds * 1000));
    while (std::chrono::steady_clock::now() < end) {
        SubscriptionMatchedStatus m;
        reader->get_subscription_matched_status(m);
        if (m.current_count > 0) was_matched = true;
        else if (was_matched) break;  // the estimator is gone: the game is over
        take_infos();
        if (graph_only) {
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
            continue;
        }
        if (!reader->wait_for_unread_message(eprosima::fastrtps::Duration_t(0, 100000000))) continue;
        sm::ArenaState_ s;
        SampleInfo info;
        while (reader->take_next_sample(&s, &info) == ReturnCode_t::RETCODE_OK) {
            if (!info.valid_data) continue;
            double stamp = s.header_().stamp_().sec_() + s.header_().stamp_().nanosec_() * 1e-9;
            if (stamp < last_stamp && errors.size() < 20) errors.push_back("arena state stamp went back");
            // A lockstep plant that re-sends a step gets that step's state again: count
            // each game time once.
            if (stamp == last_stamp) repeated++;
            else states++;
            if (first_stamp < 0.0) first_stamp = stamp;
            else if (stamp - last_stamp > max_gap) { max_gap = stamp - last_stamp; max_gap_at = last_stamp; }
            last_stamp = stamp;
            if (frames.empty() || frames.back() != s.header_().frame_id_()) frames.push_back(s.header_().frame_id_());
            max_robots = std::max(max_robots, s.robots_().size());
            for (const auto& r : s.robots_()) {
                bool ok = r.id_() < 10 && finite(r.x_()) && finite(r.y_()) && finite(r.heading_()) && r.heading_() >= 0.0 && r.heading_() < 6.2832 &&
                          r.time_in_period_() >= 0.0 && r.time_in_period_() < 20.0 && finite(r.time_in_period_sigma_()) && r.time_in_period_sigma_() >= 0.0 && r.status_() <= 3 && r.x_() > -0.5 && r.x_() < 20.5 && r.y_() > -0.5 && r.y_() < 20.5 &&
                          r.position_covariance_()[0] >= 0.0 && r.position_covariance_()[3] >= 0.0 && r.position_covariance_()[1] == r.position_covariance_()[2] && finite(r.heading_sigma_()) && r.heading_sigma_() >= 0.0;
                if (!ok && errors.size() < 20) errors.push_back("robot " + std::to_string(r.id_()) + " decoded out of range");
            }
            const auto& q = s.drone_orientation_();
            double qn = q.x_() * q.x_() + q.y_() * q.y_() + q.z_() * q.z_() + q.w_() * q.w_();
            if (!(finite(s.drone_position_().x_()) && finite(s.drone_yaw_()) && std::fabs(qn - 1.0) < 1e-6) && errors.size() < 20) errors.push_back("drone fields not finite, or its orientation not a unit quaternion");
        }
    }
    std::ostringstream out;
    out << "{\"arena_states\": " << states << ", \"repeated_states\": " << repeated << ", \"max_robots\": " << max_robots << ", \"first_stamp\": " << json_number(first_stamp, true) << ", \"max_gap\": " << json_number(max_gap, true) << ", \"max_gap_at\": " << json_number(max_gap_at, true) << ", \"last_stamp\": " << json_number(last_stamp, true) << ", \"frame_ids\": [";
    for (size_t i = 0; i < frames.size() && i < 10; ++i) out << (i ? ", " : "") << json_string(frames[i]);
    out << "], \"endpoints\": [";
    auto eps = discovery.endpoints();
    for (size_t i = 0; i < eps.size(); ++i) {
        out << (i ? ", " : "") << "{\"kind\": " << json_string(eps[i].kind) << ", \"topic\": " << json_string(eps[i].topic) << ", \"guid\": " << json_string(eps[i].guid)
            << ", \"reliable\": " << (eps[i].reliable ? "true" : "false") << ", \"transient_local\": " << (eps[i].transient_local ? "true" : "false") << "}";
    }
    out << "], \"nodes\": {";
    take_infos();
    bool first_node = true;
    auto list = [&](const std::vector<std::string>& v) {
        std::string r = "[";
        for (size_t i = 0; i < v.size(); ++i) r += (i ? ", " : "") + json_string(v[i]);
        return r + "]";
    };
    for (const auto& [gid, nodes] : graph) {
        for (const auto& [fq, e] : nodes) {
            out << (first_node ? "" : ", ") << json_string(fq) << ": {\"participant\": " << json_string(gid) << ", \"readers\": " << list(e.first) << ", \"writers\": " << list(e.second) << "}";
            first_node = false;
        }
    }
    out << "}, \"self\": " << json_string(hex_guid(p->guid()).substr(0, 24)) << ", \"errors\": " << errors_json() << "}";
    std::cout << out.str() << std::endl;
    p->set_listener(nullptr);
    finish(p);
    return errors.empty() ? 0 : 1;
}

int clock(double start_s, double seconds, double rate_hz) {
    namespace rg = rosgraph_msgs::msg::dds_;
    DomainParticipant* p = participant(nullptr);
    if (p == nullptr) return 1;
    TypeSupport type(new rg::Clock_PubSubType());
    type.register_type(p);
    Topic* topic = p->create_topic("rt/clock", type.get_type_name(), TOPIC_QOS_DEFAULT);
    // rclcpp's ClockQoS.
    DataWriterQos wq = keep_last(DATAWRITER_QOS_DEFAULT, false, false, 1);
    DataWriter* writer = p->create_publisher(PUBLISHER_QOS_DEFAULT)->create_datawriter(topic, wq);
    // Wait (up to 20 s) for a subscriber, as `ros2 bag play` would be started beside the nodes.
    auto limit = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    PublicationMatchedStatus m;
    do {
        writer->get_publication_matched_status(m);
        if (m.current_count > 0) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    } while (std::chrono::steady_clock::now() < limit);
    if (m.current_count == 0) errors.push_back("no /clock subscriber matched");
    long n = 0;
    double first = -1, last = -1;
    auto t0 = std::chrono::steady_clock::now();
    auto period = std::chrono::microseconds(static_cast<long>(1e6 / rate_hz));
    for (auto next = t0; std::chrono::duration<double>(next - t0).count() < seconds; next += period) {
        std::this_thread::sleep_until(next);
        double t = start_s + std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        rg::Clock_ c;
        c.clock_().sec_(static_cast<int32_t>(std::floor(t)));
        c.clock_().nanosec_(static_cast<uint32_t>((t - std::floor(t)) * 1e9));
        if (writer->write(&c)) {
            n++;
            if (first < 0) first = t;
            last = t;
        }
    }
    std::cout << "{\"published\": " << n << ", \"first_s\": " << json_number(first, n > 0) << ", \"last_s\": " << json_number(last, n > 0) << ", \"errors\": " << errors_json() << "}" << std::endl;
    finish(p);
    return errors.empty() ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
    std::vector<std::string> a(argv + 1, argv + argc);
    if (a.size() == 5 && a[0] == "params") {
        char* end = nullptr;
        double value = std::strtod(a[3].c_str(), &end);
        double bad = std::strtod(a[4].c_str(), &end);
        return params(a[1], a[2], value, bad);
    }
    if ((a.size() == 3 || (a.size() == 4 && a[3] == "graph")) && a[0] == "observe") return observe(std::strtod(a[1].c_str(), nullptr), a[2], a.size() == 4);
    if (a.size() == 4 && a[0] == "clock") return clock(std::strtod(a[1].c_str(), nullptr), std::strtod(a[2].c_str(), nullptr), std::strtod(a[3].c_str(), nullptr));
    std::cerr << "usage: fastdds_peer params NODE NAME VALUE BAD_VALUE | observe SECONDS READY_FILE [graph] | clock START_S SECONDS RATE_HZ" << std::endl;
    return 2;
}
