// The portfolio page's own script: says how many times the interactive face was posed (a host
// page listening to <fatpad-face> events).
const play = document.getElementById("play");
const status = document.getElementById("play-status");
let moves = 0;
play.addEventListener("pose-change", (e) => {
  if (e.detail.source !== "interaction") return;
  moves += 1;
  status.textContent = `· posed ${moves}×`;
});
play.addEventListener("error", (e) => {
  status.textContent = `· ${e.detail.message}`;
});
