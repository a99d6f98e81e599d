#pragma once
// The live browser view (docs/live-view.md): one page, embedded in the binary, served over HTTP by
// cpp-httplib. For a recording (`silo acquire --serve`) it streams every frame, Q(t) and the link's
// counters as Server-Sent Events; for results files (`silo view`) it serves every table of each
// file and follows a growing `.partial`. Read-only: no endpoint changes anything.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "silo/acquisition/live_feed.hpp"

namespace silo::live {

struct ListenAddress {
  std::string host = "127.0.0.1";
  int port = 8080;  // 0: any free port (Server::port() tells which)
};
// "[HOST:]PORT" (IPv6 as "[::1]:PORT"); throws ConfigError naming the text.
ListenAddress parse_listen_address(const std::string& text);
// 127.0.0.0/8, ::1 and "localhost": only this machine can reach the page.
bool is_loopback(const std::string& host);

struct ServeOptions {
  ListenAddress address;
  double update_interval_s = 0.1;  // how often the page gets new data (>= 10 times a second)
  double smoothing_width_s = 1.0;  // Bartlett window of Q(t), the analysis' default
  std::size_t force_channel = 0;   // of the live feed: basal force
  std::size_t mass_channel = 1;    // of the live feed: discharged mass
  double follow_interval_s = 1.0;  // files: how often a growing file is looked at
  std::optional<std::string> validate() const;
};

class Server {
 public:
  // The page of a recording, fed by the recorder through `feed` (RecorderOptions::live_feed).
  // Throws ConfigError when the address cannot be bound (in use, not local, no permission).
  static std::unique_ptr<Server> for_recording(const ServeOptions& options,
                                               std::shared_ptr<acquisition::LiveFeed> feed);
  // The page of results files; throws FormatError for a file that is not a results file.
  static std::unique_ptr<Server> for_files(const ServeOptions& options, std::vector<std::filesystem::path> files);
  ~Server();  // stop()
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  int port() const;         // the bound port
  std::string url() const;  // http://HOST:PORT/
  // Ends the event streams and the server; returns when every connection is closed.
  void stop();
  // Recording: true once the recorder's last state (file closed) has reached the page's data.
  bool recording_ended() const;

  struct Impl;

 private:
  explicit Server(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace silo::live
