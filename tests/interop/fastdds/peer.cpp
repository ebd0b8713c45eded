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
// Usage: fastdds_peer params NODE NAME VALUE BAD_VALUE
//   gets the double parameter NAME of node NODE (e.g. /arena_estimator), sets it to
//   VALUE, gets it again, then tries BAD_VALUE, and prints one JSON object:
//   {"first": .., "set_ok": .., "after": .., "bad_ok": .., "bad_reason": "..",
//    "unmatched_replies": N, "errors": [..]}
// Exit status 0 when every step got its reply, 1 otherwise. ROS_DOMAIN_ID picks the domain.

#include <chrono>
#include <cstdlib>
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

#include "rcl_interfaces.h"
#include "rcl_interfacesPubSubTypes.h"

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
        DataWriterQos wq = DATAWRITER_QOS_DEFAULT;
        wq.reliability().kind = RELIABLE_RELIABILITY_QOS;
        wq.durability().kind = VOLATILE_DURABILITY_QOS;
        wq.history().kind = KEEP_LAST_HISTORY_QOS;
        wq.history().depth = 10;
        DataReaderQos rq = DATAREADER_QOS_DEFAULT;
        rq.reliability().kind = RELIABLE_RELIABILITY_QOS;
        rq.durability().kind = VOLATILE_DURABILITY_QOS;
        rq.history().kind = KEEP_LAST_HISTORY_QOS;
        rq.history().depth = 10;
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

int params(const std::string& node, const std::string& name, double value, double bad) {
    const char* domain_env = std::getenv("ROS_DOMAIN_ID");
    DomainId_t domain = domain_env ? static_cast<DomainId_t>(std::atoi(domain_env)) : 0;
    DomainParticipantQos pq = PARTICIPANT_QOS_DEFAULT;
    pq.name("fastdds_peer");
    // rmw_fastrtps puts the security enclave in the participant's user data.
    std::string enclave = "enclave=/;";
    pq.user_data().data_vec(std::vector<eprosima::fastrtps::rtps::octet>(enclave.begin(), enclave.end()));
    DomainParticipant* p = DomainParticipantFactory::get_instance()->create_participant(domain, pq);
    if (p == nullptr) {
        std::cout << "{\"errors\": [\"cannot create a Fast DDS participant\"]}" << std::endl;
        return 1;
    }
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
        << ", \"unmatched_replies\": " << unmatched_replies << ", \"errors\": [";
    for (size_t i = 0; i < errors.size(); ++i) out << (i ? ", " : "") << json_string(errors[i]);
    out << "]}";
    std::cout << out.str() << std::endl;
    p->delete_contained_entities();
    DomainParticipantFactory::get_instance()->delete_participant(p);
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
    std::cerr << "usage: fastdds_peer params NODE NAME VALUE BAD_VALUE" << std::endl;
    return 2;
}
