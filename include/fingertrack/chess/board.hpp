#pragma once
// A virtual chess board lying on the table (world frame, docs/conventions.md): its squares, the
// volume each piece occupies, and the position. docs/chess.md describes the geometry.
#include <array>
#include <optional>
#include <string>
#include <string_view>

#include "fingertrack/core/types.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack::chess {

struct Square {
  int file = 0;  ///< 0 = a … 7 = h
  int rank = 0;  ///< 0 = rank 1 … 7 = rank 8

  bool operator==(const Square&) const = default;
};

/// "e2"; nullopt for anything that is not a file a-h and a rank 1-8.
std::optional<Square> parseSquare(std::string_view text);
std::string squareName(const Square& square);

enum class Colour { kWhite, kBlack };
enum class PieceKind { kPawn, kKnight, kBishop, kRook, kQueen, kKing };

struct Piece {
  PieceKind kind = PieceKind::kPawn;
  Colour colour = Colour::kWhite;

  bool operator==(const Piece&) const = default;
};

/// FEN letter: upper case for white ("K"), lower case for black ("k").
char pieceLetter(const Piece& piece);

/// Where the board lies on the table, how big its pieces are and how a grip lets go. The
/// geometry's defaults are the
/// simulator's board (docs/simulator.md, "Chess"): 5 cm squares, centred at the world origin,
/// files a→h along world +x, ranks 1→8 along world +y, on the table top z = 0.
struct BoardOptions {
  /// Edge of one square, m.
  double square_size = 0.05;
  /// World position of the board's centre (the corner shared by d4, e4, d5 and e5), m.
  Vec3 centre{0.0, 0.0, 0.0};
  /// Angle from world +x to the board's file direction (a→h), about world +z.
  double yaw_deg = 0.0;
  /// A piece is a vertical cylinder standing on its square's centre: radius as a fraction of
  /// square_size, and height, m. The simulator's grasp puts the fingertip at 0.045 m, the top.
  double piece_radius_fraction = 0.4;
  double piece_height = 0.045;
  /// How far outside its cylinder the fingertip may be and still pick the piece, m.
  double grab_tolerance = 0.015;
  /// A released piece stays where it was when the finger began to open: the held piece follows
  /// the fingertip only while the flexion α is within this much of its largest value since the
  /// grab. (The RELEASE fires well into the stretch, when the tip has already swung forward.)
  double opening_deg = 5.0;

  Violations validate() const;

  /// World point → board frame: x along the files from the a-file edge, y along the ranks from
  /// the rank-1 edge, z up from the board surface, m.
  Vec3 toBoard(const Vec3& p_world) const;
  Vec3 toWorld(const Vec3& p_board) const;
  /// Centre of the square on the board surface, world frame.
  Vec3 squareCentre(const Square& square) const;
  /// The square under a point (its vertical projection), nullopt off the board. A point on the
  /// line between two squares belongs to the one of higher file / rank.
  std::optional<Square> squareUnder(const Vec3& p_world) const;
  /// Whether the point is inside the piece volume of `square` widened by grab_tolerance, and
  /// its distance from the cylinder's axis in the board plane (for choosing between pieces).
  std::optional<double> insidePieceVolume(const Square& square, const Vec3& p_world) const;
};

/// The pieces on the 64 squares.
class Position {
 public:
  /// The standard initial position.
  static Position initial();
  static Position empty() { return Position{}; }

  const std::optional<Piece>& at(const Square& square) const { return squares_[index(square)]; }
  void set(const Square& square, std::optional<Piece> piece) { squares_[index(square)] = piece; }
  int pieceCount() const;
  /// The piece placement field of FEN ("rnbqkbnr/pppppppp/8/…").
  std::string fenPlacement() const;

 private:
  static std::size_t index(const Square& square) {
    return static_cast<std::size_t>(square.rank * 8 + square.file);
  }
  std::array<std::optional<Piece>, 64> squares_{};
};

}  // namespace fingertrack::chess
