#include <gtest/gtest.h>

#include "fingertrack/chess/board.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/scenario.hpp"

namespace fingertrack::chess {
namespace {

TEST(ChessBoard, DefaultsAreTheSimulatorsBoard) {
  const BoardOptions board;
  EXPECT_EQ(board.square_size, sim::kChessSquareSize);
  for (int rank = 0; rank < 8; ++rank)
    for (int file = 0; file < 8; ++file)
      EXPECT_LT((board.squareCentre({file, rank}) - sim::chessSquareCentre({file, rank})).norm(), 1e-12)
          << squareName({file, rank});
}

TEST(ChessBoard, SquareNamesRoundTrip) {
  for (int rank = 0; rank < 8; ++rank) {
    for (int file = 0; file < 8; ++file) {
      const Square square{file, rank};
      EXPECT_EQ(parseSquare(squareName(square)), square);
    }
  }
  EXPECT_EQ(squareName({4, 1}), "e2");
  EXPECT_FALSE(parseSquare("i1"));
  EXPECT_FALSE(parseSquare("a9"));
  EXPECT_FALSE(parseSquare("a0"));
  EXPECT_FALSE(parseSquare("e"));
  EXPECT_FALSE(parseSquare("e22"));
}

TEST(ChessBoard, SquareUnderAtTheEdges) {
  const BoardOptions board;
  const double s = board.square_size;
  const double eps = 1e-9;
  // The corners of the board: a1 at (−4s, −4s), h8 ends at (+4s, +4s).
  EXPECT_EQ(board.squareUnder({-4 * s + eps, -4 * s + eps, 0.0}), (Square{0, 0}));
  EXPECT_EQ(board.squareUnder({4 * s - eps, 4 * s - eps, 0.0}), (Square{7, 7}));
  EXPECT_EQ(board.squareUnder({4 * s - eps, -4 * s + eps, 0.3}), (Square{7, 0}));
  EXPECT_FALSE(board.squareUnder({-4 * s - eps, 0.0, 0.0}));
  EXPECT_FALSE(board.squareUnder({4 * s + eps, 0.0, 0.0}));
  EXPECT_FALSE(board.squareUnder({0.0, -4 * s - eps, 0.0}));
  EXPECT_FALSE(board.squareUnder({0.0, 4 * s + eps, 0.0}));
  // Either side of the line between the d and e files, and of ranks 4 and 5 (the centre).
  EXPECT_EQ(board.squareUnder({-eps, -eps, 0.0}), (Square{3, 3}));
  EXPECT_EQ(board.squareUnder({eps, eps, 0.0}), (Square{4, 4}));
  EXPECT_EQ(board.squareUnder({-eps, eps, 0.0}), (Square{3, 4}));
  // Height does not matter: the square under the point.
  EXPECT_EQ(board.squareUnder({0.5 * s, -2.5 * s, 0.2}), (Square{4, 1}));
}

TEST(ChessBoard, MovedAndTurnedBoard) {
  BoardOptions board;
  board.centre = Vec3(0.3, -0.1, 0.02);
  board.yaw_deg = 90.0;  // files a→h along world +y, ranks 1→8 along world −x
  const Vec3 e2 = board.squareCentre({4, 1});
  EXPECT_NEAR(e2.x(), 0.3 + 2.5 * board.square_size, 1e-12);
  EXPECT_NEAR(e2.y(), -0.1 + 0.5 * board.square_size, 1e-12);
  EXPECT_NEAR(e2.z(), 0.02, 1e-12);
  EXPECT_EQ(board.squareUnder(e2 + Vec3(0.0, 0.0, 0.04)), (Square{4, 1}));
  EXPECT_LT((board.toWorld(board.toBoard(Vec3(0.1, 0.2, 0.3))) - Vec3(0.1, 0.2, 0.3)).norm(), 1e-12);
}

TEST(ChessBoard, PieceVolumeWithTolerance) {
  BoardOptions board;
  board.grab_tolerance = 0.01;
  const Square e2{4, 1};
  const Vec3 centre = board.squareCentre(e2);
  const double radius = board.piece_radius_fraction * board.square_size;
  EXPECT_NEAR(*board.insidePieceVolume(e2, centre + Vec3(0.0, 0.0, 0.02)), 0.0, 1e-12);
  EXPECT_TRUE(board.insidePieceVolume(e2, centre + Vec3(radius + 0.009, 0.0, board.piece_height + 0.009)));
  EXPECT_FALSE(board.insidePieceVolume(e2, centre + Vec3(radius + 0.011, 0.0, 0.02)));
  EXPECT_FALSE(board.insidePieceVolume(e2, centre + Vec3(0.0, 0.0, board.piece_height + 0.011)));
  EXPECT_FALSE(board.insidePieceVolume(e2, centre + Vec3(0.0, 0.0, -0.011)));
}

TEST(ChessBoard, InvalidOptionsAreRefused) {
  BoardOptions board;
  EXPECT_TRUE(board.validate().empty());
  board.square_size = 0.0;
  board.piece_radius_fraction = 0.7;
  const Violations violations = board.validate();
  ASSERT_EQ(violations.size(), 2u);
  EXPECT_EQ(violations[0].key, "square_size");
  EXPECT_EQ(violations[1].key, "piece_radius_fraction");
}

TEST(ChessPosition, InitialPosition) {
  const Position position = Position::initial();
  EXPECT_EQ(position.fenPlacement(), "rnbqkbnr/pppppppp/8/8/8/8/PPPPPPPP/RNBQKBNR");
  EXPECT_EQ(position.pieceCount(), 32);
  EXPECT_EQ(position.at({4, 0}), (Piece{PieceKind::kKing, Colour::kWhite}));
  EXPECT_EQ(position.at({3, 7}), (Piece{PieceKind::kQueen, Colour::kBlack}));
  EXPECT_FALSE(position.at({4, 3}));
}

}  // namespace
}  // namespace fingertrack::chess
