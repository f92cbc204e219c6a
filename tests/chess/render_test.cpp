#include <gtest/gtest.h>

#include "fingertrack/chess/render.hpp"

namespace fingertrack::chess {
namespace {

cv::Vec3b at(const cv::Mat& image, const cv::Point2d& p) { return image.at<cv::Vec3b>(cvRound(p.y), cvRound(p.x)); }

TEST(ChessRender, PiecesAndFingertipWhereTheBoardSays) {
  const BoardOptions board;
  const BoardImageOptions options;
  ChessGame game{board};
  const cv::Mat before = renderBoard(game, std::nullopt, options);
  ASSERT_EQ(before.cols, 8 * options.square_px + 2 * options.margin_px);
  ASSERT_EQ(before.type(), CV_8UC3);
  auto squarePixel = [&](const char* name, double dx = 0.0) {
    return boardPixel(board, board.toBoard(board.squareCentre(*parseSquare(name))), options) + cv::Point2d(dx, 0.0);
  };
  // Just inside the edge of a piece's disc: the piece's colour (its letter sits in the middle).
  const double inside_px = 0.8 * board.piece_radius_fraction * options.square_px;
  EXPECT_GT(at(before, squarePixel("e2", inside_px))[0], 200);  // white pawn
  EXPECT_LT(at(before, squarePixel("e7", inside_px))[0], 60);   // black pawn
  const cv::Vec3b empty_e4 = at(before, squarePixel("e4", inside_px));

  ASSERT_TRUE(game.grab(board.squareCentre(*parseSquare("e2")) + Vec3(0, 0, 0.04), 1.4));
  game.drag(board.squareCentre(*parseSquare("e4")) + Vec3(0, 0, 0.04), 1.4);
  ASSERT_TRUE(game.release());
  const Vec3 tip = board.squareCentre(*parseSquare("c6")) + Vec3(0, 0, 0.1);
  const cv::Mat after = renderBoard(game, tip, options);
  EXPECT_GT(at(after, squarePixel("e4", inside_px))[0], 200);
  EXPECT_NE(at(after, squarePixel("e4", inside_px)), empty_e4);
  // The fingertip: a red dot.
  const cv::Vec3b red = at(after, boardPixel(board, board.toBoard(tip), options));
  EXPECT_EQ(red, cv::Vec3b(0, 0, 255));
}

}  // namespace
}  // namespace fingertrack::chess
