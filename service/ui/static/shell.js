// What every page shares with the shell around it: the error banner, polling, navigation.
// It imports no page, so pages and the router (app.js) both import it without a circle.

/** Show an error above the page (null hides it). */
export function banner(message) {
  const el = document.getElementById("banner");
  el.hidden = !message;
  el.textContent = message || "";
}

/** Go to a page of the dashboard without reloading (the router draws it). */
export function navigate(path, replace = false) {
  if (replace) history.replaceState(null, "", path);
  else history.pushState(null, "", path);
  window.dispatchEvent(new Event("simknot:navigated"));
}

/**
 * Run `tick` now and then every `ms` while the page is shown (paused while the tab is
 * hidden); `tick` returning false stops it. The page's cleanup stops it too.
 */
export function poll(tick, ms, page) {
  let timer = null;
  let stopped = false;
  const run = async () => {
    if (stopped) return;
    if (!document.hidden) {
      try {
        const more = await tick();
        banner(null);
        if (more === false) return;
      } catch (error) {
        if (stopped) return;
        banner(error.message);
      }
    }
    if (!stopped) timer = setTimeout(run, ms);
  };
  run();
  page.stops.push(() => {
    stopped = true;
    clearTimeout(timer);
  });
}
