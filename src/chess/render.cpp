#include "fingertrack/chess/render.hpp"

#include <opencv2/imgproc.hpp>

namespace fingertrack::chess {

namespace {

const cv::Scalar kLightSquare(181, 217, 240);
const cv::Scalar kDarkSquare(99, 136, 181);
const cv::Scalar kMoveHighlight(80, 200, 230);
const cv::Scalar kWhitePiece(245, 245, 245);
const cv::Scalar kBlackPiece(30, 30, 30);
const cv::Scalar kTipColour(0, 0, 255);
const cv::Scalar kLabelColour(40, 40, 40);

cv::Point toCvPoint(const cv::Point2d& p) { return {cvRound(p.x), cvRound(p.y)}; }

void drawPiece(cv::Mat& image, const Piece& piece, const cv::Point2d& centre, double radius_px) {
  const bool white = piece.colour == Colour::kWhite;
  cv::circle(image, toCvPoint(centre), cvRound(radius_px), white ? kWhitePiece : kBlackPiece, cv::FILLED,
             cv::LINE_AA);
  cv::circle(image, toCvPoint(centre), cvRound(radius_px), white ? kBlackPiece : kWhitePiece, 1, cv::LINE_AA);
  const std::string letter(1, static_cast<char>(pieceLetter(Piece{piece.kind, Colour::kWhite})));
  const double scale = radius_px / 22.0;
  int baseline = 0;
  const cv::Size size = cv::getTextSize(letter, cv::FONT_HERSHEY_SIMPLEX, scale, 2, &baseline);
  const cv::Point origin(cvRound(centre.x) - size.width / 2, cvRound(centre.y) + size.height / 2);
  cv::putText(image, letter, origin, cv::FONT_HERSHEY_SIMPLEX, scale, white ? kBlackPiece : kWhitePiece, 2,
              cv::LINE_AA);
}

}  // namespace

cv::Point2d boardPixel(const BoardOptions& board, const Vec3& p_board, const BoardImageOptions& options) {
  const double px_per_m = options.square_px / board.square_size;
  return {options.margin_px + p_board.x() * px_per_m - 0.5,
          options.margin_px + 8.0 * options.square_px - p_board.y() * px_per_m - 0.5};
}

cv::Mat renderBoard(const ChessGame& game, const std::optional<Vec3>& tip_world, const BoardImageOptions& options) {
  const BoardOptions& board = game.board();
  const int s = options.square_px;
  const int m = options.margin_px;
  cv::Mat image(8 * s + 2 * m, 8 * s + 2 * m, CV_8UC3, cv::Scalar(225, 225, 225));
  const std::optional<Move>& last = game.lastMove();
  for (int rank = 0; rank < 8; ++rank) {
    for (int file = 0; file < 8; ++file) {
      const Square square{file, rank};
      const bool highlighted = last && (last->from == square || last->to == square);
      const cv::Rect cell(m + file * s, m + (7 - rank) * s, s, s);
      cv::rectangle(image, cell, highlighted ? kMoveHighlight : ((file + rank) % 2 == 1 ? kLightSquare : kDarkSquare),
                    cv::FILLED);
    }
  }
  for (int i = 0; i < 8; ++i) {
    const std::string file(1, static_cast<char>('a' + i));
    const std::string rank(1, static_cast<char>('1' + i));
    cv::putText(image, file, {m + i * s + s / 2 - 5, 8 * s + m + m - 6}, cv::FONT_HERSHEY_SIMPLEX, 0.5,
                kLabelColour, 1, cv::LINE_AA);
    cv::putText(image, rank, {6, m + (7 - i) * s + s / 2 + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.5, kLabelColour, 1,
                cv::LINE_AA);
  }
  const double radius_px = board.piece_radius_fraction * s;
  for (int rank = 0; rank < 8; ++rank)
    for (int file = 0; file < 8; ++file)
      if (const auto& piece = game.position().at({file, rank}))
        drawPiece(image, *piece, boardPixel(board, board.toBoard(board.squareCentre({file, rank})), options),
                  radius_px);
  if (const auto& held = game.held())
    drawPiece(image, held->piece, boardPixel(board, board.toBoard(held->piece_world), options), radius_px);
  if (tip_world) {
    const cv::Point tip = toCvPoint(boardPixel(board, board.toBoard(*tip_world), options));
    cv::circle(image, tip, s / 6, kTipColour, 2, cv::LINE_AA);
    cv::circle(image, tip, 2, kTipColour, cv::FILLED);
  }
  return image;
}

}  // namespace fingertrack::chess
