// fingertrack-chess: the paper's augmented-reality chess demo as an LCM client of fingertrackd
// (docs/chess.md). It listens to FINGERTRACK_POSE and FINGERTRACK_GRAB as any renderer would,
// keeps a virtual board on the table, and prints every move in coordinate notation, one a line.
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <lcm/lcm-cpp.hpp>
#include <opencv2/imgcodecs.hpp>

#include "fingertrack/chess/game.hpp"
#include "fingertrack/chess/render.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/grab_event_t.hpp"
#include "fingertrack/pose_t.hpp"
#include "fingertrack/publish/lcm_publisher.hpp"
#include "fingertrack/publish/messages.hpp"

namespace {

using namespace fingertrack;
using namespace fingertrack::chess;

volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

struct Renderer {
  ChessGame game;
  std::string png_dir;
  /// The latest fingertip and flexion of a pose that was not LOST.
  std::optional<Vec3> tip;
  double alpha = 0.0;
  bool verbose = false;

  void onPose(const lcm::ReceiveBuffer*, const std::string&, const pose_t* pose) {
    if (pose->tracking_state == pose_t::LOST) return;
    tip = Vec3(pose->tip_position[0], pose->tip_position[1], pose->tip_position[2]);
    alpha = pose->alpha;
    game.drag(*tip, alpha);
  }

  void onGrab(const lcm::ReceiveBuffer*, const std::string&, const grab_event_t* event) {
    if (event->type == grab_event_t::GRAB) {
      const Vec3 event_tip(event->tip_position[0], event->tip_position[1], event->tip_position[2]);
      // The publisher zeroes a tip it could not compute (docs/lcm.md); the last pose is better.
      const Vec3 at = event_tip == Vec3::Zero() && tip ? *tip : event_tip;
      if (game.held())
        std::fprintf(stderr, "fingertrack-chess: grab at %s while holding a piece: ignored\n", where(at).c_str());
      else if (!game.grab(at, alpha))
        std::fprintf(stderr, "fingertrack-chess: grab at %s: no piece there\n", where(at).c_str());
      else if (verbose)
        std::fprintf(stderr, "fingertrack-chess: grab %s\n", describe(at).c_str());
      return;
    }
    if (event->type != grab_event_t::RELEASE || !game.held()) return;
    const Vec3 dropped_at = game.held()->piece_world;
    if (verbose) std::fprintf(stderr, "fingertrack-chess: drop %s\n", describe(dropped_at).c_str());
    const std::optional<Move> move = game.release();
    if (!move) {
      std::fprintf(stderr, "fingertrack-chess: release at %s: no move\n", where(dropped_at).c_str());
      return;
    }
    std::printf("%s\n", move->uci().c_str());
    std::fflush(stdout);
    if (!png_dir.empty()) writePng(*move);
  }

  /// The square under a point and the point's offset from that square's centre, mm.
  std::string describe(const Vec3& p_world) const {
    const std::optional<Square> square = game.board().squareUnder(p_world);
    if (!square) return "off the board";
    const Vec3 offset = game.board().toBoard(p_world) - game.board().toBoard(game.board().squareCentre(*square));
    char text[96];
    std::snprintf(text, sizeof text, "at %s %+.1f %+.1f %+.1f mm from its centre", squareName(*square).c_str(),
                  1e3 * offset.x(), 1e3 * offset.y(), 1e3 * offset.z());
    return text;
  }

  std::string where(const Vec3& p_world) const {
    const std::optional<Square> square = game.board().squareUnder(p_world);
    return square ? squareName(*square) : "off the board";
  }

  void writePng(const Move& move) const {
    char name[64];
    std::snprintf(name, sizeof name, "move_%03d_%s.png", game.moveCount(), move.uci().c_str());
    const std::string path = (std::filesystem::path(png_dir) / name).string();
    if (!cv::imwrite(path, renderBoard(game, tip)))
      std::fprintf(stderr, "fingertrack-chess: cannot write %s\n", path.c_str());
  }
};

/// Bad board options are reported against the command-line option that set them.
void checkBoardOptions(const BoardOptions& board) {
  const std::map<std::string, std::string> option_of = {
      {"square_size", "--square-size"},   {"centre.x", "--board-centre"},
      {"centre.y", "--board-centre"},     {"centre.z", "--board-centre"},
      {"yaw_deg", "--board-yaw-deg"},     {"piece_radius_fraction", "--piece-radius-fraction"},
      {"piece_height", "--piece-height"}, {"grab_tolerance", "--grab-tolerance"},
      {"opening_deg", "--opening-deg"}};
  const Violations violations = board.validate();
  if (violations.empty()) return;
  const Violation& first = violations.front();
  const auto option = option_of.find(first.key);
  throw InputError("command line", option == option_of.end() ? first.key : option->second, first.value, first.rule);
}

Vec3 parseTriple(const std::vector<double>& values, const std::string& option) {
  if (values.size() != 3)
    throw InputError("command line", option, std::to_string(values.size()) + " values", "must be X,Y,Z in metres");
  return {values[0], values[1], values[2]};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"fingertrack-chess: moves chess pieces on a virtual board with the tracked fingertip (LCM client)"};
  std::string url = kDefaultLcmUrl;
  BoardOptions board;
  std::vector<double> centre{board.centre.x(), board.centre.y(), board.centre.z()};
  std::string png_dir;
  int max_moves = 0;
  bool verbose = false;
  double seconds = 0.0;
  app.add_option("--lcm-url", url, "LCM URL to listen on (the daemon's default; file://LOG?speed=0 reads a log)")
      ->capture_default_str();
  app.add_option("--square-size", board.square_size, "edge of a square, m (the simulator's board)")
      ->capture_default_str();
  app.add_option("--board-centre", centre, "world position of the board centre X,Y,Z, m")
      ->delimiter(',')
      ->expected(3)
      ->capture_default_str();
  app.add_option("--board-yaw-deg", board.yaw_deg, "angle from world +x to the files a→h about world +z")
      ->capture_default_str();
  app.add_option("--piece-height", board.piece_height, "height of every piece, m")->capture_default_str();
  app.add_option("--piece-radius-fraction", board.piece_radius_fraction, "piece radius / square size")
      ->capture_default_str();
  app.add_option("--grab-tolerance", board.grab_tolerance,
                 "how far outside a piece the fingertip may be at GRAB and still pick it, m")
      ->capture_default_str();
  app.add_option("--opening-deg", board.opening_deg,
                 "a held piece stops following the fingertip once the finger opened by this much")
      ->capture_default_str();
  app.add_option("--png-dir", png_dir, "write the board and fingertip to DIR/move_NNN_<move>.png after each move");
  app.add_flag("--verbose", verbose, "report every grab and drop on stderr with its offset from the square centre");
  app.add_option("--moves", max_moves, "exit 0 after this many moves (0 = never)")->capture_default_str();
  app.add_option("--seconds", seconds, "exit 0 after this many seconds (0 = never)")->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "fingertrack-chess: %s\n", e.what());
    return kExitBadInput;
  }
  try {
    board.centre = parseTriple(centre, "--board-centre");
    checkBoardOptions(board);
    if (max_moves < 0) throw InputError("command line", "--moves", std::to_string(max_moves), "must be >= 0");
    if (!(seconds >= 0.0)) throw InputError("command line", "--seconds", formatValue(seconds), "must be >= 0");
    if (!png_dir.empty() && !std::filesystem::is_directory(png_dir))
      throw InputError("command line", "--png-dir", png_dir, "must be an existing directory");
    Renderer renderer{ChessGame(board), png_dir, std::nullopt, 0.0, verbose};

    lcm::LCM lcm(url);
    if (!lcm.good()) throw InputError("command line", "--lcm-url", url, "LCM cannot open it");
    // A renderer may drop poses it cannot draw in time, never a grab or a release.
    lcm.subscribe(kPoseChannel, &Renderer::onPose, &renderer)->setQueueCapacity(1000);
    lcm.subscribe(kGrabChannel, &Renderer::onGrab, &renderer)->setQueueCapacity(0);
    std::signal(SIGINT, onSignal);
    std::signal(SIGTERM, onSignal);
    std::fprintf(stderr, "fingertrack-chess: listening to %s and %s on %s\n", kPoseChannel, kGrabChannel,
                 url.c_str());

    const auto start = std::chrono::steady_clock::now();
    while (!g_stop && (max_moves == 0 || renderer.game.moveCount() < max_moves)) {
      if (seconds > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >= seconds)
        break;
      if (lcm.handleTimeout(100) < 0) {
        // A signal interrupts the wait; the file provider ends with its log; any other
        // provider failing is an error.
        if (g_stop || url.rfind("file://", 0) == 0) break;
        std::fprintf(stderr, "fingertrack-chess: LCM stopped receiving on %s\n", url.c_str());
        return 1;
      }
    }
    std::fprintf(stderr, "fingertrack-chess: %d moves; position %s\n", renderer.game.moveCount(),
                 renderer.game.position().fenPlacement().c_str());
    return 0;
  } catch (const InputError& e) {
    std::fprintf(stderr, "fingertrack-chess: %s\n", e.what());
    return kExitBadInput;
  }
}
