#include "fingertrack/chess/board.hpp"

#include <cmath>

namespace fingertrack::chess {

std::optional<Square> parseSquare(std::string_view text) {
  if (text.size() != 2 || text[0] < 'a' || text[0] > 'h' || text[1] < '1' || text[1] > '8')
    return std::nullopt;
  return Square{text[0] - 'a', text[1] - '1'};
}

std::string squareName(const Square& square) {
  return {static_cast<char>('a' + square.file), static_cast<char>('1' + square.rank)};
}

char pieceLetter(const Piece& piece) {
  constexpr std::string_view kLetters = "pnbrqk";
  const char letter = kLetters[static_cast<std::size_t>(piece.kind)];
  return piece.colour == Colour::kWhite ? static_cast<char>(letter - 'a' + 'A') : letter;
}

Violations BoardOptions::validate() const {
  Checks c;
  c.inRange("square_size", square_size, 0.005, 1.0)
      .finite("centre.x", centre.x())
      .finite("centre.y", centre.y())
      .finite("centre.z", centre.z())
      .finite("yaw_deg", yaw_deg)
      .inRange("piece_radius_fraction", piece_radius_fraction, 0.05, 0.5)
      .positive("piece_height", piece_height)
      .nonNegative("grab_tolerance", grab_tolerance)
      .inRange("opening_deg", opening_deg, 0.0, 90.0);
  return c.take();
}

namespace {

Mat3 yawRotation(double yaw_deg) {
  return Eigen::AngleAxisd(degToRad(yaw_deg), Vec3::UnitZ()).toRotationMatrix();
}

}  // namespace

Vec3 BoardOptions::toBoard(const Vec3& p_world) const {
  const Vec3 half_board(4.0 * square_size, 4.0 * square_size, 0.0);
  return yawRotation(yaw_deg).transpose() * (p_world - centre) + half_board;
}

Vec3 BoardOptions::toWorld(const Vec3& p_board) const {
  const Vec3 half_board(4.0 * square_size, 4.0 * square_size, 0.0);
  return centre + yawRotation(yaw_deg) * (p_board - half_board);
}

Vec3 BoardOptions::squareCentre(const Square& square) const {
  return toWorld(Vec3((square.file + 0.5) * square_size, (square.rank + 0.5) * square_size, 0.0));
}

std::optional<Square> BoardOptions::squareUnder(const Vec3& p_world) const {
  const Vec3 p = toBoard(p_world);
  const double file = std::floor(p.x() / square_size);
  const double rank = std::floor(p.y() / square_size);
  if (!(file >= 0.0 && file < 8.0 && rank >= 0.0 && rank < 8.0)) return std::nullopt;
  return Square{static_cast<int>(file), static_cast<int>(rank)};
}

std::optional<double> BoardOptions::insidePieceVolume(const Square& square, const Vec3& p_world) const {
  const Vec3 p = toBoard(p_world);
  const Vec3 axis = toBoard(squareCentre(square));
  const double off_axis = (p - axis).head<2>().norm();
  const bool inside = off_axis <= piece_radius_fraction * square_size + grab_tolerance &&
                      p.z() >= -grab_tolerance && p.z() <= piece_height + grab_tolerance;
  if (!inside) return std::nullopt;
  return off_axis;
}

Position Position::initial() {
  Position position;
  constexpr std::array<PieceKind, 8> kBackRank{PieceKind::kRook,  PieceKind::kKnight, PieceKind::kBishop,
                                               PieceKind::kQueen, PieceKind::kKing,   PieceKind::kBishop,
                                               PieceKind::kKnight, PieceKind::kRook};
  for (int file = 0; file < 8; ++file) {
    const PieceKind back = kBackRank[static_cast<std::size_t>(file)];
    position.set({file, 0}, Piece{back, Colour::kWhite});
    position.set({file, 1}, Piece{PieceKind::kPawn, Colour::kWhite});
    position.set({file, 6}, Piece{PieceKind::kPawn, Colour::kBlack});
    position.set({file, 7}, Piece{back, Colour::kBlack});
  }
  return position;
}

int Position::pieceCount() const {
  int count = 0;
  for (const auto& piece : squares_) count += piece ? 1 : 0;
  return count;
}

std::string Position::fenPlacement() const {
  std::string fen;
  for (int rank = 7; rank >= 0; --rank) {
    int empty_run = 0;
    for (int file = 0; file < 8; ++file) {
      const auto& piece = at({file, rank});
      if (!piece) {
        ++empty_run;
        continue;
      }
      if (empty_run > 0) fen += static_cast<char>('0' + empty_run);
      empty_run = 0;
      fen += pieceLetter(*piece);
    }
    if (empty_run > 0) fen += static_cast<char>('0' + empty_run);
    if (rank > 0) fen += '/';
  }
  return fen;
}

}  // namespace fingertrack::chess
