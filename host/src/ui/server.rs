//! The HTTP side of `twinarm ui`: the page (embedded in the binary, or the
//! files of a directory) and the WebSocket API on `/ws` (axum on tokio).

use core::net::SocketAddr;
use core::time::Duration;
use std::path::PathBuf;
use std::sync::Arc;

use axum::Router;
use axum::extract::State;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::response::Response;
use axum::routing::get;
use serde_json::json;
use tokio::sync::broadcast::error::RecvError;
use tower_http::services::ServeDir;

use super::api;
use super::session::App;

/// Serves until the process ends: the page from `web_dir`, or the embedded
/// one when `None`; `ready` gets the bound address.
pub async fn serve(
    app: Arc<App>,
    addr: SocketAddr,
    web_dir: Option<PathBuf>,
    ready: impl FnOnce(SocketAddr),
) -> std::io::Result<()> {
    let router = Router::new().route("/ws", get(upgrade));
    let router = match web_dir {
        Some(dir) => router.fallback_service(ServeDir::new(dir).append_index_html_on_directories(true)),
        None => router.fallback(super::page::serve),
    };
    let router = router.with_state(Arc::clone(&app));
    let listener = tokio::net::TcpListener::bind(addr).await?;
    ready(listener.local_addr()?);
    // idle states for the pages, five a second
    let a = Arc::clone(&app);
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(Duration::from_millis(200));
        loop {
            tick.tick().await;
            let a = Arc::clone(&a);
            let _ = tokio::task::spawn_blocking(move || a.push_idle_state()).await;
        }
    });
    axum::serve(listener, router).await
}

/// Largest WebSocket message taken from the page, bytes (a request is under
/// 1 KiB; the library's default is 64 MiB, parsed whole into JSON).
pub const MAX_REQUEST_BYTES: usize = 64 * 1024;

async fn upgrade(ws: WebSocketUpgrade, State(app): State<Arc<App>>) -> Response {
    ws.max_message_size(MAX_REQUEST_BYTES)
        .max_frame_size(MAX_REQUEST_BYTES)
        .on_upgrade(move |socket| client(socket, app))
}

async fn send(socket: &mut WebSocket, text: String) -> bool {
    socket.send(Message::Text(text.into())).await.is_ok()
}

async fn client(mut socket: WebSocket, app: Arc<App>) {
    let mut events = app.subscribe();
    let mut hello = vec![app.info().to_string(), app.scene_message().to_string()];
    if let Some(e) = app.last_experiment() {
        hello.push(json!({"type": "experiment", "experiment": e}).to_string());
    }
    for h in hello {
        if !send(&mut socket, h).await {
            return;
        }
    }
    loop {
        tokio::select! {
            msg = socket.recv() => {
                let answer = match msg {
                    Some(Ok(Message::Text(t))) => {
                        let text = t.to_string();
                        let a = Arc::clone(&app);
                        match tokio::task::spawn_blocking(move || a.handle(&text)).await {
                            Ok(v) => v,
                            Err(e) => api::error(None, None, &format!("the request failed inside the server: {e}")),
                        }
                    }
                    Some(Ok(Message::Binary(_))) => {
                        api::error(None, None, "binary messages are not understood: send JSON text")
                    }
                    Some(Ok(Message::Close(_))) | None | Some(Err(_)) => return,
                    Some(Ok(_)) => continue,
                };
                if !send(&mut socket, answer.to_string()).await {
                    return;
                }
            }
            ev = events.recv() => match ev {
                Ok(text) => {
                    if !send(&mut socket, text).await {
                        return;
                    }
                }
                Err(RecvError::Lagged(_)) => continue,
                Err(RecvError::Closed) => return,
            }
        }
    }
}
