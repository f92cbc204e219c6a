#pragma once
// What the fingertip does to the board: a GRAB inside a piece picks it up, the piece follows the
// fingertip until the finger begins to open, a RELEASE drops it on the square under it. It is a
// renderer's bookkeeping, not a rules engine: any piece may go anywhere except onto a piece of
// its own side.
#include <optional>
#include <string>

#include "fingertrack/chess/board.hpp"

namespace fingertrack::chess {

struct Move {
  Square from;
  Square to;
  Piece piece;
  /// The opponent's piece that stood on `to`.
  std::optional<Piece> captured;
  /// A pawn reaching the last rank becomes a queen.
  std::optional<PieceKind> promotion;
  /// The king moved two files along its home rank: the rook jumped over it.
  bool castling = false;

  /// Coordinate notation: "e2e4", "e7e8q" for a promotion.
  std::string uci() const;
};

/// The piece in the hand.
struct HeldPiece {
  Piece piece;
  Square from;
  /// Where the piece is, world frame, m: the fingertip until the finger began to open.
  Vec3 piece_world{0.0, 0.0, 0.0};
  /// The largest flexion α since the grab, rad.
  double max_alpha = 0.0;
};

class ChessGame {
 public:
  /// Throws InputError("board", key, value, rule) for invalid options.
  explicit ChessGame(const BoardOptions& board, Position position = Position::initial());

  /// A GRAB with the fingertip here and flexion α (rad): picks up the piece whose volume holds
  /// the tip (the one with the nearest axis if several do). False when no piece is there or one
  /// is already held.
  bool grab(const Vec3& tip_world, double alpha);
  /// A pose while a piece is held (ignored otherwise): the piece follows the fingertip unless
  /// the finger has opened by more than BoardOptions::opening_deg.
  void drag(const Vec3& tip_world, double alpha);
  /// A RELEASE: the move, when the held piece is over another square of the board that does
  /// not hold a piece of its own side; otherwise the piece goes back to where it was picked up
  /// and nothing moved.
  std::optional<Move> release();

  const BoardOptions& board() const { return board_; }
  const Position& position() const { return position_; }
  const std::optional<HeldPiece>& held() const { return held_; }
  const std::optional<Move>& lastMove() const { return last_move_; }
  int moveCount() const { return move_count_; }

 private:
  BoardOptions board_;
  Position position_;
  std::optional<HeldPiece> held_;
  std::optional<Move> last_move_;
  int move_count_ = 0;
};

}  // namespace fingertrack::chess
