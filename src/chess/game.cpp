#include "fingertrack/chess/game.hpp"

#include <algorithm>
#include <cstdlib>

namespace fingertrack::chess {

std::string Move::uci() const {
  std::string text = squareName(from) + squareName(to);
  if (promotion) text += static_cast<char>(pieceLetter(Piece{*promotion, Colour::kBlack}));
  return text;
}

ChessGame::ChessGame(const BoardOptions& board, Position position) : board_(board), position_(position) {
  throwIfInvalid("board", board_.validate());
}

bool ChessGame::grab(const Vec3& tip_world, double alpha) {
  if (held_) return false;
  std::optional<Square> best;
  double best_off_axis = 0.0;
  for (int rank = 0; rank < 8; ++rank) {
    for (int file = 0; file < 8; ++file) {
      const Square square{file, rank};
      if (!position_.at(square)) continue;
      const std::optional<double> off_axis = board_.insidePieceVolume(square, tip_world);
      if (off_axis && (!best || *off_axis < best_off_axis)) {
        best = square;
        best_off_axis = *off_axis;
      }
    }
  }
  if (!best) return false;
  held_ = HeldPiece{*position_.at(*best), *best, tip_world, alpha};
  position_.set(*best, std::nullopt);
  return true;
}

void ChessGame::drag(const Vec3& tip_world, double alpha) {
  if (!held_) return;
  held_->max_alpha = std::max(held_->max_alpha, alpha);
  if (alpha >= held_->max_alpha - degToRad(board_.opening_deg)) held_->piece_world = tip_world;
}

std::optional<Move> ChessGame::release() {
  if (!held_) return std::nullopt;
  const HeldPiece held = *held_;
  held_.reset();
  const std::optional<Square> to = board_.squareUnder(held.piece_world);
  const std::optional<Piece> occupant = to ? position_.at(*to) : std::nullopt;
  if (!to || *to == held.from || (occupant && occupant->colour == held.piece.colour)) {
    position_.set(held.from, held.piece);
    return std::nullopt;
  }
  Move move{held.from, *to, held.piece, occupant, std::nullopt, false};
  const int last_rank = held.piece.colour == Colour::kWhite ? 7 : 0;
  const int home_rank = held.piece.colour == Colour::kWhite ? 0 : 7;
  Piece placed = held.piece;
  if (held.piece.kind == PieceKind::kPawn && to->rank == last_rank) {
    move.promotion = PieceKind::kQueen;
    placed.kind = PieceKind::kQueen;
  }
  position_.set(*to, placed);
  if (held.piece.kind == PieceKind::kKing && held.from.rank == home_rank && to->rank == home_rank &&
      std::abs(to->file - held.from.file) == 2) {
    const bool king_side = to->file > held.from.file;
    const Square rook_from{king_side ? 7 : 0, home_rank};
    const Square rook_to{king_side ? to->file - 1 : to->file + 1, home_rank};
    const std::optional<Piece> rook = position_.at(rook_from);
    if (rook && rook->kind == PieceKind::kRook && rook->colour == held.piece.colour && !position_.at(rook_to)) {
      position_.set(rook_from, std::nullopt);
      position_.set(rook_to, rook);
      move.castling = true;
    }
  }
  last_move_ = move;
  ++move_count_;
  return move;
}

}  // namespace fingertrack::chess
