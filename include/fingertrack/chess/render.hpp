#pragma once
// A top view of the virtual board (rank 8 at the top, as white sees it) with the pieces, the
// held piece under the fingertip, the last move and the fingertip itself, drawn with OpenCV.
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "fingertrack/chess/game.hpp"

namespace fingertrack::chess {

struct BoardImageOptions {
  int square_px = 64;
  /// Room for the file letters and rank digits around the board.
  int margin_px = 24;
};

/// BGR image of (8 · square_px + 2 · margin_px)² pixels. `tip_world` (when known) is drawn as a
/// red ring where it projects vertically onto the board.
cv::Mat renderBoard(const ChessGame& game, const std::optional<Vec3>& tip_world,
                    const BoardImageOptions& options = {});

/// Pixel of a board-frame point (x, y on the board surface, m) in renderBoard's image.
cv::Point2d boardPixel(const BoardOptions& board, const Vec3& p_board, const BoardImageOptions& options);

}  // namespace fingertrack::chess
