// rpp_anchor: the anchor of benches/bus_bench.py --anchor. A bare rclcpp node that answers
// each sensor_msgs/JointState on `joint_states` with one sensor_msgs/JointState on
// `joint_commands` (names theta1, d2, d3; effort = -kp * position - kd * velocity; header
// stamp = the state's stamp), so that the CPU of `rpp_controller` at 1 kHz can be compared
// with what a minimal ROS 2 node pays for the same two topics. No timers, one
// SingleThreadedExecutor (rclcpp::spin), default NodeOptions.
//
// QoS as rpp_controller's (src/node/controller/mod.rs): joint_states best effort,
// volatile, KeepLast(10) (matches rpp_sim's reliable KeepLast(10) publisher; on loopback it
// loses nothing, the counts at exit say so), joint_commands reliable, volatile,
// KeepLast(10). `-p states_reliable:=true` makes the subscription reliable.
//
// At SIGINT/SIGTERM (rclcpp's handlers) it prints one line:
//   rpp_anchor: <rmw>: received N states, sent M commands, skipped K
// (K: states without the three joints; no command is sent for them).
//
// Usage: rpp_anchor [--ros-args -p kp:=10.0 -p kd:=1.0 -p states_reliable:=false ...]

#include <rclcpp/rclcpp.hpp>
#include <rmw/rmw.h>
#include <sensor_msgs/msg/joint_state.hpp>

#include <array>
#include <cinttypes>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

namespace {

const std::array<std::string, 3> kJoints{"theta1", "d2", "d3"};

class Anchor : public rclcpp::Node {
public:
  Anchor() : rclcpp::Node("rpp_anchor") {
    kp_ = declare_parameter("kp", 10.0);
    kd_ = declare_parameter("kd", 1.0);
    const bool reliable = declare_parameter("states_reliable", false);
    rclcpp::QoS state_qos = rclcpp::QoS(rclcpp::KeepLast(10)).durability_volatile();
    if (reliable) {
      state_qos.reliable();
    } else {
      state_qos.best_effort();
    }
    const rclcpp::QoS cmd_qos = rclcpp::QoS(rclcpp::KeepLast(10)).reliable().durability_volatile();
    cmd_.name.assign(kJoints.begin(), kJoints.end());
    cmd_.effort.assign(kJoints.size(), 0.0);
    pub_ = create_publisher<sensor_msgs::msg::JointState>("joint_commands", cmd_qos);
    sub_ = create_subscription<sensor_msgs::msg::JointState>(
        "joint_states", state_qos, [this](const sensor_msgs::msg::JointState &msg) { on_state(msg); });
  }

  void report() const {
    std::printf("rpp_anchor: %s: received %" PRIu64 " states, sent %" PRIu64 " commands, skipped %" PRIu64 "\n",
                rmw_get_implementation_identifier(), received_, sent_, skipped_);
    std::fflush(stdout);
  }

private:
  // The index of each of kJoints in the state's names (recomputed only when they change).
  bool map_names(const sensor_msgs::msg::JointState &msg) {
    if (mapped_ && msg.name == last_names_) {
      return true;
    }
    mapped_ = false;
    for (std::size_t j = 0; j < kJoints.size(); ++j) {
      std::size_t k = 0;
      while (k < msg.name.size() && msg.name[k] != kJoints[j]) {
        ++k;
      }
      if (k == msg.name.size() || k >= msg.position.size()) {
        return false;
      }
      index_[j] = k;
    }
    last_names_ = msg.name;
    mapped_ = true;
    return true;
  }

  void on_state(const sensor_msgs::msg::JointState &msg) {
    ++received_;
    if (!map_names(msg)) {
      ++skipped_;
      return;
    }
    for (std::size_t j = 0; j < kJoints.size(); ++j) {
      const std::size_t k = index_[j];
      const double v = k < msg.velocity.size() ? msg.velocity[k] : 0.0;
      cmd_.effort[j] = -kp_ * msg.position[k] - kd_ * v;
    }
    cmd_.header.stamp = msg.header.stamp;
    pub_->publish(cmd_);
    ++sent_;
  }

  double kp_{10.0};
  double kd_{1.0};
  sensor_msgs::msg::JointState cmd_;
  std::vector<std::string> last_names_;
  std::array<std::size_t, 3> index_{};
  bool mapped_{false};
  std::uint64_t received_{0};
  std::uint64_t sent_{0};
  std::uint64_t skipped_{0};
  rclcpp::Publisher<sensor_msgs::msg::JointState>::SharedPtr pub_;
  rclcpp::Subscription<sensor_msgs::msg::JointState>::SharedPtr sub_;
};

}  // namespace

int main(int argc, char **argv) {
  rclcpp::init(argc, argv);
  auto node = std::make_shared<Anchor>();
  rclcpp::spin(node);  // returns once SIGINT/SIGTERM has shut the context down
  node->report();
  node.reset();
  rclcpp::shutdown();
  return 0;
}
