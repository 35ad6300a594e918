//! The HTTP side of `twinarm ui`: the page (embedded in the
//! binary, or the files of a directory), the page's token on `/token`, the
//! robot's link hulls on `/api/robot/hulls` ([`super::hulls`]) and the
//! WebSocket API on `/ws` (axum on tokio).
//!
//! Each connection has a reader and a writer task. The reader answers
//! `stop` at once; every other request runs on the blocking pool and its
//! answer comes back through a channel to the writer, so state pushes and a
//! stop never wait behind a plan, an experiment or a page that reads slowly. Access rules: [`super::access`].

use core::net::SocketAddr;
use core::time::Duration;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use axum::Router;
use axum::body::Bytes;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Query, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use futures_util::{SinkExt, StreamExt};
use serde::Deserialize;
use serde_json::json;
use tokio::sync::broadcast::error::RecvError;
use tower_http::services::ServeDir;

use super::access;
use super::api;
use super::hulls;
use super::session::App;

/// What the routes share.
#[derive(Clone, Debug)]
struct Shared {
    app: Arc<App>,
    token: Arc<str>,
    bound: SocketAddr,
    /// The body of `/api/robot/hulls`, made once (or why it cannot be).
    hulls: Arc<Result<Bytes, String>>,
}

/// Serves until the process ends: the page from `web_dir`, or the embedded
/// one when `None`; `ready` gets the bound address. `token` is the
/// per-process token `/ws` requires.
pub async fn serve(
    app: Arc<App>,
    addr: SocketAddr,
    web_dir: Option<PathBuf>,
    token: String,
    ready: impl FnOnce(SocketAddr),
) -> std::io::Result<()> {
    let listener = tokio::net::TcpListener::bind(addr).await?;
    let bound = listener.local_addr()?;
    let shared = Shared {
        app: Arc::clone(&app),
        token: token.into(),
        bound,
        hulls: Arc::new(hulls::shipped_body().map(Bytes::from).map_err(|e| e.to_string())),
    };
    let router = Router::new()
        .route("/ws", get(upgrade))
        .route("/token", get(token_route))
        .route("/api/robot/hulls", get(hulls_route));
    let router = match web_dir {
        Some(dir) => router.fallback_service(ServeDir::new(dir).append_index_html_on_directories(true)),
        None => router.fallback(super::page::serve),
    };
    let router = router.with_state(shared);
    ready(bound);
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

fn refuse(status: StatusCode, why: &str) -> Response {
    (status, format!("twinarm ui: {why}\n")).into_response()
}

fn header_str(headers: &HeaderMap, name: header::HeaderName) -> Option<&str> {
    headers.get(name).and_then(|v| v.to_str().ok())
}

/// The page's token, for pages served from this server's own host name.
async fn token_route(State(s): State<Shared>, headers: HeaderMap) -> Response {
    let host = header_str(&headers, header::HOST).unwrap_or("");
    if !access::host_allowed(host, &s.bound) {
        return refuse(StatusCode::FORBIDDEN, &format!("Host {host:?} is not this server's"));
    }
    (
        [
            (header::CACHE_CONTROL, "no-store"),
            (header::CONTENT_TYPE, "application/json"),
        ],
        json!({"token": &*s.token}).to_string(),
    )
        .into_response()
}

/// The link hulls (the embedded asset in the page's form), for pages
/// served from this server's own host name.
async fn hulls_route(State(s): State<Shared>, headers: HeaderMap) -> Response {
    let host = header_str(&headers, header::HOST).unwrap_or("");
    if !access::host_allowed(host, &s.bound) {
        return refuse(StatusCode::FORBIDDEN, &format!("Host {host:?} is not this server's"));
    }
    match &*s.hulls {
        Ok(body) => ([(header::CONTENT_TYPE, "application/json")], body.clone()).into_response(),
        Err(e) => refuse(
            StatusCode::INTERNAL_SERVER_ERROR,
            &format!("the robot's link hulls: {e}"),
        ),
    }
}

#[derive(Debug, Deserialize)]
struct WsQuery {
    token: Option<String>,
}

async fn upgrade(
    ws: WebSocketUpgrade,
    State(s): State<Shared>,
    headers: HeaderMap,
    Query(q): Query<WsQuery>,
) -> Response {
    let host = header_str(&headers, header::HOST).unwrap_or("");
    if !access::host_allowed(host, &s.bound) {
        return refuse(StatusCode::FORBIDDEN, &format!("Host {host:?} is not this server's"));
    }
    let origin = header_str(&headers, header::ORIGIN);
    if !access::origin_allowed(origin, host) {
        return refuse(
            StatusCode::FORBIDDEN,
            &format!("a WebSocket from Origin {origin:?} is refused: only the page of http://{host}/ may connect"),
        );
    }
    match q.token.as_deref() {
        None => {
            return refuse(
                StatusCode::UNAUTHORIZED,
                "/ws needs ?token= (the page gets it from /token)",
            );
        }
        Some(t) if !access::token_matches(t, &s.token) => {
            return refuse(StatusCode::UNAUTHORIZED, "the token on /ws is not this process's");
        }
        Some(_) => {}
    }
    let app = s.app;
    ws.max_message_size(MAX_REQUEST_BYTES)
        .max_frame_size(MAX_REQUEST_BYTES)
        .on_upgrade(move |socket| client(socket, app))
}

async fn client(socket: WebSocket, app: Arc<App>) {
    let (mut sink, mut stream) = socket.split();
    let mut events = app.subscribe();
    let (answer_tx, mut answers) = tokio::sync::mpsc::unbounded_channel::<String>();
    let mut hello = vec![app.info().to_string(), app.scene_message().to_string()];
    if let Some(e) = app.last_experiment() {
        hello.push(json!({"type": "experiment", "experiment": e}).to_string());
    }
    // the writer: answers first, then the pushes; a page that reads slowly
    // makes the pushes lag (skipped states), never the reader below
    let writer = tokio::spawn(async move {
        for h in hello {
            if sink.send(Message::Text(h.into())).await.is_err() {
                return;
            }
        }
        loop {
            let text = tokio::select! {
                biased;
                a = answers.recv() => match a {
                    Some(a) => a,
                    None => return,
                },
                ev = events.recv() => match ev {
                    Ok(t) => t,
                    Err(RecvError::Lagged(_)) => continue,
                    Err(RecvError::Closed) => return,
                },
            };
            if sink.send(Message::Text(text.into())).await.is_err() {
                return;
            }
        }
    });
    // the reader: `stop` is answered here at once, everything else off the loop
    while let Some(msg) = stream.next().await {
        let answer = match msg {
            Ok(Message::Text(t)) => {
                let arrived = Instant::now();
                let text = t.to_string();
                match app.handle_now(&text, arrived) {
                    Some(v) => v,
                    None => {
                        let a = Arc::clone(&app);
                        let tx = answer_tx.clone();
                        tokio::spawn(async move {
                            let v = match tokio::task::spawn_blocking(move || a.handle(&text)).await {
                                Ok(v) => v,
                                Err(e) => api::error(None, None, &format!("the request failed inside the server: {e}")),
                            };
                            // the connection may have closed meanwhile
                            let _ = tx.send(v.to_string());
                        });
                        continue;
                    }
                }
            }
            Ok(Message::Binary(_)) => api::error(None, None, "binary messages are not understood: send JSON text"),
            Ok(Message::Close(_)) | Err(_) => break,
            Ok(_) => continue,
        };
        if answer_tx.send(answer.to_string()).is_err() {
            break;
        }
    }
    writer.abort();
}
