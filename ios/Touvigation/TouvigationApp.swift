// The app's entry point: one full-screen web view (WebViewController).

import SwiftUI

@main
struct TouvigationApp: App {
    var body: some Scene {
        WindowGroup {
            WebViewContainer()
        }
    }
}

struct WebViewContainer: UIViewControllerRepresentable {
    func makeUIViewController(context: Context) -> WebViewController {
        WebViewController()
    }

    func updateUIViewController(_ controller: WebViewController, context: Context) {}
}
