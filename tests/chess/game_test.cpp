#include <gtest/gtest.h>

#include "fingertrack/chess/game.hpp"
#include "fingertrack/core/input_error.hpp"

namespace fingertrack::chess {
namespace {

constexpr double kBent = degToRad(80.0);

Square sq(const char* name) { return *parseSquare(name); }

/// Where the simulator's grasp puts the fingertip: over the square centre at the piece top.
Vec3 grasp(const BoardOptions& board, const char* square, const Vec3& offset = Vec3::Zero()) {
  return board.squareCentre(sq(square)) + Vec3(0.0, 0.0, board.piece_height) + offset;
}

/// Grab at `from`, drag over `to` with the finger bent, release.
std::optional<Move> play(ChessGame& game, const char* from, const char* to) {
  if (!game.grab(grasp(game.board(), from), kBent)) return std::nullopt;
  game.drag(grasp(game.board(), to), kBent);
  return game.release();
}

TEST(ChessGame, OrdinaryMove) {
  ChessGame game{BoardOptions{}};
  const std::optional<Move> move = play(game, "e2", "e4");
  ASSERT_TRUE(move);
  EXPECT_EQ(move->uci(), "e2e4");
  EXPECT_FALSE(move->captured);
  EXPECT_EQ(game.position().fenPlacement(), "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR");
  EXPECT_EQ(game.moveCount(), 1);
  EXPECT_FALSE(game.held());
}

TEST(ChessGame, GrabOutsideAnyPieceMovesNothing) {
  const BoardOptions board;
  ChessGame game{board};
  // Empty square, above a piece, beside a piece beyond the tolerance, off the board.
  EXPECT_FALSE(game.grab(grasp(board, "e4"), kBent));
  EXPECT_FALSE(game.grab(grasp(board, "e2", Vec3(0.0, 0.0, board.grab_tolerance + 0.005)), kBent));
  const double radius = board.piece_radius_fraction * board.square_size;
  // Towards the empty e3: no other piece's volume there either.
  EXPECT_FALSE(game.grab(grasp(board, "e2", Vec3(0.0, radius + board.grab_tolerance + 0.001, -0.01)), kBent));
  EXPECT_FALSE(game.grab(Vec3(0.5, 0.5, 0.02), kBent));
  EXPECT_FALSE(game.held());
  EXPECT_FALSE(game.release());
  EXPECT_EQ(game.position().fenPlacement(), Position::initial().fenPlacement());
  EXPECT_EQ(game.moveCount(), 0);
}

TEST(ChessGame, GrabWithinTheTolerancePicksThePiece) {
  const BoardOptions board;
  ChessGame game{board};
  const double radius = board.piece_radius_fraction * board.square_size;
  // Beside the board's edge, where no other piece is near.
  ASSERT_TRUE(game.grab(grasp(board, "g1", Vec3(0.0, -radius - 0.5 * board.grab_tolerance, 0.0)), kBent));
  EXPECT_EQ(game.held()->piece, (Piece{PieceKind::kKnight, Colour::kWhite}));
  EXPECT_EQ(game.held()->from, sq("g1"));
  EXPECT_FALSE(game.position().at(sq("g1")));
  // One piece at a time.
  EXPECT_FALSE(game.grab(grasp(board, "f2"), kBent));
}

TEST(ChessGame, NearestOfTwoPiecesIsPicked) {
  BoardOptions board;
  board.grab_tolerance = board.square_size;  // every neighbour's volume reaches the tip
  ChessGame game{board};
  ASSERT_TRUE(game.grab(grasp(board, "d2", Vec3(0.3 * board.square_size, 0.0, 0.0)), kBent));
  EXPECT_EQ(game.held()->from, sq("d2"));
}

TEST(ChessGame, ReleaseOnTheSameSquareMovesNothing) {
  const BoardOptions board;
  ChessGame game{board};
  ASSERT_TRUE(game.grab(grasp(board, "b1"), kBent));
  game.drag(grasp(board, "b1", Vec3(0.4 * board.square_size, -0.3 * board.square_size, 0.03)), kBent);
  EXPECT_FALSE(game.release());
  EXPECT_EQ(game.position().fenPlacement(), Position::initial().fenPlacement());
  EXPECT_EQ(game.moveCount(), 0);
  EXPECT_FALSE(game.lastMove());
}

TEST(ChessGame, DropOffTheBoardPutsThePieceBack) {
  const BoardOptions board;
  ChessGame game{board};
  ASSERT_TRUE(game.grab(grasp(board, "a2"), kBent));
  game.drag(board.squareCentre(sq("a2")) + Vec3(-board.square_size, 0.0, 0.05), kBent);
  EXPECT_FALSE(game.release());
  EXPECT_EQ(game.position().at(sq("a2")), (Piece{PieceKind::kPawn, Colour::kWhite}));
}

TEST(ChessGame, DropOnOwnPieceMovesNothing) {
  ChessGame game{BoardOptions{}};
  EXPECT_FALSE(play(game, "d1", "d2"));
  EXPECT_EQ(game.position().fenPlacement(), Position::initial().fenPlacement());
}

TEST(ChessGame, Capture) {
  ChessGame game{BoardOptions{}};
  ASSERT_TRUE(play(game, "e2", "e4"));
  ASSERT_TRUE(play(game, "d7", "d5"));
  const std::optional<Move> capture = play(game, "e4", "d5");
  ASSERT_TRUE(capture);
  EXPECT_EQ(capture->uci(), "e4d5");
  EXPECT_EQ(capture->captured, (Piece{PieceKind::kPawn, Colour::kBlack}));
  EXPECT_EQ(game.position().pieceCount(), 31);
  EXPECT_EQ(game.position().at(sq("d5")), (Piece{PieceKind::kPawn, Colour::kWhite}));
  EXPECT_EQ(game.position().fenPlacement(), "rnbqkbnr/ppp1pppp/8/3P4/8/8/PPPP1PPP/RNBQKBNR");
  // The queen takes back.
  const std::optional<Move> recapture = play(game, "d8", "d5");
  ASSERT_TRUE(recapture);
  EXPECT_EQ(recapture->captured, (Piece{PieceKind::kPawn, Colour::kWhite}));
  EXPECT_EQ(game.position().pieceCount(), 30);
  EXPECT_EQ(game.moveCount(), 4);
}

TEST(ChessGame, PieceStaysWhereTheFingerBeganToOpen) {
  const BoardOptions board;
  ChessGame game{board};
  ASSERT_TRUE(game.grab(grasp(board, "e2"), degToRad(55.0)));
  game.drag(grasp(board, "e2"), degToRad(80.0));  // the bend goes on after the GRAB fired
  game.drag(grasp(board, "e3"), degToRad(79.0));
  game.drag(grasp(board, "e4"), degToRad(80.5));
  // Stretching: the tip swings forward a square before the RELEASE fires.
  game.drag(grasp(board, "e4", Vec3(0.0, 0.0, 0.0)), degToRad(80.5 - board.opening_deg + 0.5));
  game.drag(grasp(board, "e5"), degToRad(60.0));
  game.drag(grasp(board, "e6"), degToRad(40.0));
  const std::optional<Move> move = game.release();
  ASSERT_TRUE(move);
  EXPECT_EQ(move->uci(), "e2e4");
}

TEST(ChessGame, PromotionToQueen) {
  Position position = Position::empty();
  position.set(sq("e7"), Piece{PieceKind::kPawn, Colour::kWhite});
  position.set(sq("b2"), Piece{PieceKind::kPawn, Colour::kBlack});
  position.set(sq("a1"), Piece{PieceKind::kRook, Colour::kWhite});
  ChessGame game{BoardOptions{}, position};
  const std::optional<Move> white = play(game, "e7", "e8");
  ASSERT_TRUE(white);
  EXPECT_EQ(white->uci(), "e7e8q");
  EXPECT_EQ(game.position().at(sq("e8")), (Piece{PieceKind::kQueen, Colour::kWhite}));
  const std::optional<Move> black = play(game, "b2", "a1");
  ASSERT_TRUE(black);
  EXPECT_EQ(black->uci(), "b2a1q");
  EXPECT_EQ(black->captured, (Piece{PieceKind::kRook, Colour::kWhite}));
  EXPECT_EQ(game.position().at(sq("a1")), (Piece{PieceKind::kQueen, Colour::kBlack}));
}

TEST(ChessGame, CastlingMovesTheRook) {
  Position position = Position::initial();
  for (const char* name : {"f1", "g1", "b8", "c8", "d8"}) position.set(sq(name), std::nullopt);
  ChessGame game{BoardOptions{}, position};
  const std::optional<Move> short_castle = play(game, "e1", "g1");
  ASSERT_TRUE(short_castle);
  EXPECT_EQ(short_castle->uci(), "e1g1");
  EXPECT_TRUE(short_castle->castling);
  EXPECT_EQ(game.position().at(sq("f1")), (Piece{PieceKind::kRook, Colour::kWhite}));
  EXPECT_FALSE(game.position().at(sq("h1")));
  const std::optional<Move> long_castle = play(game, "e8", "c8");
  ASSERT_TRUE(long_castle);
  EXPECT_TRUE(long_castle->castling);
  EXPECT_EQ(game.position().fenPlacement(), "2kr1bnr/pppppppp/8/8/8/8/PPPPPPPP/RNBQ1RK1");
}

TEST(ChessGame, InvalidBoardIsInputError) {
  BoardOptions board;
  board.piece_height = -0.01;
  try {
    ChessGame game{board};
    FAIL() << "accepted a negative piece height";
  } catch (const InputError& error) {
    EXPECT_EQ(error.key(), "piece_height");
  }
}

}  // namespace
}  // namespace fingertrack::chess
